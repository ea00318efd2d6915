//! Where each body's ephemeris comes from, per group: the planets (the Sun
//! and the Earth seen from Jupiter) and the Galilean moons, each either
//! the embedded analytic ephemeris (docs/scenarios/juice-europa.md ("The embedded ephemeris")) or an SPK kernel
//! (feature `spice`). A scenario's `[ephemeris]` table and the command
//! line's `--planets`/`--moons` choose; every output that used a kernel
//! says so through [`Ephemeris::describe`].
//!
//! A planetary kernel (DE440 and its kind) has the Jupiter system's
//! barycentre B, not Jupiter's centre J, which the simulator's states are
//! relative to. With `sᵢ` the moons relative to J and `M = μ_J + Σ μᵢ`,
//! `B = J + Σ μᵢ sᵢ / M`, so a body's state relative to J is its state
//! relative to B plus `Σ μᵢ sᵢ / M`: up to about 230 km and 1 m/s, the
//! moons being those in use (the four Galilean moons carry all but
//! 10⁻⁵ of the satellites' mass).

use crate::physics::body::{Body, MOONS};
use crate::physics::ephemeris::{AnalyticEphemeris, BodyState, Ephemeris, EphemerisError};
use guidance_core::Epoch;
use serde::{Deserialize, Serialize};

/// Where one group of bodies comes from.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(from = "String", into = "String")]
pub enum Source {
    /// The embedded analytic ephemeris.
    #[default]
    Embedded,
    /// An SPK kernel at this path.
    Spk(String),
}

impl From<String> for Source {
    fn from(s: String) -> Source {
        if s == "embedded" {
            Source::Embedded
        } else {
            Source::Spk(s)
        }
    }
}

impl From<Source> for String {
    fn from(s: Source) -> String {
        match s {
            Source::Embedded => "embedded".into(),
            Source::Spk(p) => p,
        }
    }
}

/// The ephemeris of each group of bodies (scenario table `[ephemeris]`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EphemerisChoice {
    /// The Sun and the Earth: `"embedded"` or a planetary SPK's path.
    pub planets: Source,
    /// The Galilean moons: `"embedded"` or a Jovian satellite SPK's path.
    pub moons: Source,
}

/// Why a chosen ephemeris could not be opened.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChoiceError {
    /// The kernel was refused.
    #[cfg(feature = "spice")]
    #[error("ephemeris.{group}: {source}")]
    Kernel {
        /// `planets` or `moons`.
        group: &'static str,
        /// Why.
        source: crate::physics::spice::KernelError,
    },
    /// A kernel was named to a build without SPICE support.
    #[error("ephemeris.{group} = \"{path}\" names an SPK kernel, but this sim-host was built without SPICE support (cargo build --release -p sim-host --features spice)")]
    NoSpice {
        /// `planets` or `moons`.
        group: &'static str,
        /// The kernel named.
        path: String,
    },
}

#[cfg(feature = "spice")]
type Kernel = crate::physics::spice::SpkFile;

/// No kernel can exist without SPICE support.
#[cfg(not(feature = "spice"))]
enum Kernel {}

#[cfg(feature = "spice")]
fn open_kernel(group: &'static str, path: &str, bodies: &[Body], from: Epoch, to: Epoch) -> Result<Kernel, ChoiceError> {
    use crate::physics::spice::naif_id;
    let refused = |source| ChoiceError::Kernel { group, source };
    let k = Kernel::load(path).map_err(refused)?;
    for &b in bodies {
        let observer = if group == "planets" { BARYCENTRE } else { JUPITER };
        k.check(naif_id(b), observer, from, to).map_err(refused)?;
    }
    Ok(k)
}

#[cfg(not(feature = "spice"))]
fn open_kernel(group: &'static str, path: &str, _: &[Body], _: Epoch, _: Epoch) -> Result<Kernel, ChoiceError> {
    Err(ChoiceError::NoSpice { group, path: path.into() })
}

/// State of `body` from kernel `k`, relative to `observer` (NAIF id).
#[cfg(feature = "spice")]
fn kernel_state(k: &Kernel, body: Body, observer: i32, epoch: Epoch) -> Result<BodyState, EphemerisError> {
    k.state(crate::physics::spice::naif_id(body), observer, epoch).map_err(|_| EphemerisError::Kernel { body, epoch_s: epoch.0 })
}

#[cfg(not(feature = "spice"))]
fn kernel_state(k: &Kernel, _: Body, _: i32, _: Epoch) -> Result<BodyState, EphemerisError> {
    match *k {}
}

/// NAIF ids of the observers: the planets' kernel gives the Jupiter
/// barycentre, the moons' kernel Jupiter's centre.
const BARYCENTRE: i32 = 5;
const JUPITER: i32 = 599;

impl EphemerisChoice {
    /// Both groups embedded.
    pub fn is_embedded(&self) -> bool {
        self.planets == Source::Embedded && self.moons == Source::Embedded
    }

    /// What this choice is, as outputs state it.
    pub fn describe(&self) -> String {
        const EMBEDDED: &str = "embedded analytic (ephemeris-data.md)";
        match (&self.planets, &self.moons) {
            (Source::Embedded, Source::Embedded) => EMBEDDED.into(),
            (Source::Spk(p), Source::Embedded) => format!(
                "hybrid: the Sun and the Earth from SPK {p}, the Galilean moons {EMBEDDED}, Jupiter's centre placed from the \
                 kernel's system barycentre by those moons"
            ),
            (Source::Embedded, Source::Spk(m)) => format!("hybrid: the Galilean moons from SPK {m}, the Sun and the Earth {EMBEDDED}"),
            (Source::Spk(p), Source::Spk(m)) => {
                format!("the Sun and the Earth from SPK {p}, the Galilean moons from SPK {m}, Jupiter's centre placed from the system barycentre by those moons")
            }
        }
    }

    /// Open the kernels chosen, each checked over `[from, to]` for the
    /// bodies it must give (the Sun and the Earth; the four moons).
    pub fn open(&self, from: Epoch, to: Epoch) -> Result<ChosenEphemeris, ChoiceError> {
        let planets = match &self.planets {
            Source::Embedded => None,
            Source::Spk(p) => Some(open_kernel("planets", p, &[Body::Sun, Body::Earth], from, to)?),
        };
        let moons = match &self.moons {
            Source::Embedded => None,
            Source::Spk(p) => Some(open_kernel("moons", p, &MOONS, from, to)?),
        };
        Ok(ChosenEphemeris { describe: self.describe(), planets, moons })
    }
}

/// The ephemeris an [`EphemerisChoice`] opened.
pub struct ChosenEphemeris {
    describe: String,
    planets: Option<Kernel>,
    moons: Option<Kernel>,
}

impl ChosenEphemeris {
    /// The embedded analytic ephemeris, through this type.
    pub fn embedded() -> ChosenEphemeris {
        ChosenEphemeris { describe: EphemerisChoice::default().describe(), planets: None, moons: None }
    }

    /// Jupiter's centre relative to the system barycentre,
    /// `−Σ μᵢ sᵢ / (μ_J + Σ μᵢ)` over the moons in use.
    pub fn centre_from_barycentre(&self, epoch: Epoch) -> Result<BodyState, EphemerisError> {
        let (mut sum, mut mass) = ([0.0; 6], Body::Jupiter.mu_km3_s2());
        for m in MOONS {
            let s = self.state(m, epoch)?;
            let mu = m.mu_km3_s2();
            mass += mu;
            sum.iter_mut().zip(s).for_each(|(a, x)| *a += mu * x);
        }
        Ok(sum.map(|a| -a / mass))
    }
}

impl Ephemeris for ChosenEphemeris {
    fn state(&self, body: Body, epoch: Epoch) -> Result<BodyState, EphemerisError> {
        if !epoch.0.is_finite() {
            return Err(EphemerisError::NonFiniteEpoch(epoch.0));
        }
        let kernel = match body {
            Body::Jupiter => return Ok([0.0; 6]),
            Body::Sun | Body::Earth => &self.planets,
            _ => &self.moons,
        };
        match (kernel, body) {
            (None, _) => AnalyticEphemeris.state(body, epoch),
            (Some(k), Body::Sun | Body::Earth) => {
                let s = kernel_state(k, body, BARYCENTRE, epoch)?;
                let c = self.centre_from_barycentre(epoch)?;
                Ok(core::array::from_fn(|i| s[i] - c[i]))
            }
            (Some(k), _) => kernel_state(k, body, JUPITER, epoch),
        }
    }

    fn position(&self, body: Body, epoch: Epoch) -> Result<[f64; 3], EphemerisError> {
        let embedded = match body {
            Body::Jupiter => true,
            Body::Sun | Body::Earth => self.planets.is_none(),
            _ => self.moons.is_none(),
        };
        if embedded {
            // The embedded ephemeris' own positions, bit for bit.
            AnalyticEphemeris.position(body, epoch)
        } else {
            self.state(body, epoch).map(|s| [s[0], s[1], s[2]])
        }
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_read_and_write_as_strings() {
        let c: EphemerisChoice = toml::from_str("planets = \"/k/de440.bsp\"").unwrap();
        assert_eq!(c, EphemerisChoice { planets: Source::Spk("/k/de440.bsp".into()), moons: Source::Embedded });
        assert!(!c.is_embedded());
        assert!(c.describe().starts_with("hybrid: the Sun and the Earth from SPK /k/de440.bsp"));
        assert_eq!(serde_json::to_string(&c).unwrap(), r#"{"planets":"/k/de440.bsp","moons":"embedded"}"#);
        assert!(toml::from_str::<EphemerisChoice>("planet = \"x\"").is_err());
    }

    #[test]
    fn the_embedded_choice_gives_the_embedded_bits() {
        let (c, a) = (ChosenEphemeris::embedded(), AnalyticEphemeris);
        let t = Epoch(967_723_200.0 + 12_345.6);
        for b in [Body::Io, Body::Europa, Body::Ganymede, Body::Callisto, Body::Sun, Body::Earth] {
            assert_eq!(c.position(b, t).unwrap(), a.position(b, t).unwrap());
            assert_eq!(c.state(b, t).unwrap(), a.state(b, t).unwrap());
        }
        assert_eq!(c.describe(), a.describe());
    }

    #[test]
    fn jupiters_centre_and_the_moons_have_the_barycentre_fixed() {
        // μ_J c + Σ μᵢ (c + sᵢ) = 0: the barycentre is the origin.
        let c = ChosenEphemeris::embedded();
        let t = Epoch(967_723_200.0 + 5.0 * 86_400.0);
        let centre = c.centre_from_barycentre(t).unwrap();
        for (i, ci) in centre.iter().enumerate() {
            let mut b = Body::Jupiter.mu_km3_s2() * ci;
            for m in MOONS {
                b += m.mu_km3_s2() * (ci + c.state(m, t).unwrap()[i]);
            }
            assert!(b.abs() < 1e-9 * Body::Jupiter.mu_km3_s2(), "axis {i}: {b}");
        }
        let r = (centre[0].powi(2) + centre[1].powi(2) + centre[2].powi(2)).sqrt();
        // At most Σ μᵢ aᵢ / μ_J: 20 + 17 + 84 + 107 km.
        assert!(r > 0.0 && r < 230.0, "{r} km");
    }
}
