//! An ephemeris tabulated as Chebyshev series, the way SPK type 2 stores
//! one: over a span, each body's position in equal segments, each
//! coordinate `x(s) = Σₖ cₖ Tₖ(s)` on the segment mapped to `s ∈ [−1, 1]`.
//!
//! A campaign flies thousands of trajectories through the same few months:
//! fitting the source once over them makes the force model's ephemeris a
//! few dozen multiply-adds instead of a dozen sines (the analytic
//! ephemeris was three quarters of a campaign's time). Only positions are
//! tabulated, the force model's need: velocities (flyby geometry,
//! range-rate) stay the source's, which for the analytic ephemeris are
//! exact derivatives, whereas the series' derivative would carry the
//! source's rounding noise amplified by `2N²/h`. Outside the span the
//! source answers itself, so nothing is refused that the source gives.
//!
//! The fit interpolates the source at the `N` Chebyshev–Gauss nodes
//! `sⱼ = cos(π (j + ½)/N)`: `cₖ = (2/N) Σⱼ x(sⱼ) cos(π k (j + ½)/N)`, `c₀`
//! halved (Press et al., *Numerical Recipes*, §5.8), evaluated by
//! Clenshaw's recurrence. For a moon on a near-circular orbit of rate `ω`
//! the coefficients of a segment of length `h` fall as
//! `2a Jₖ(ωh/2) ≈ 2a (ωh/4)ᵏ/k!`: for Io (the fastest, `ωh/4 = 0.89` with
//! [`SEGMENT_S`]) the first one left out, `k = 16`, is `6·10⁻⁹` km. The
//! analytic source itself is only smooth to its rounding, about 10⁻⁵ km
//! (angles of 10⁶ degrees since its element epoch): the table agrees with
//! it to that (both measured in the tests).

use crate::physics::body::Body;
use crate::physics::ephemeris::{BodyState, Ephemeris, EphemerisError};
use guidance_core::Epoch;

/// Coefficients per coordinate and segment.
pub const COEFFS: usize = 16;

/// Segment length, s: a day, 0.56 of Io's orbit.
pub const SEGMENT_S: f64 = 86_400.0;

/// The bodies tabulated (Jupiter is the origin).
const TABULATED: [Body; 6] = [Body::Io, Body::Europa, Body::Ganymede, Body::Callisto, Body::Sun, Body::Earth];

/// One segment of one body: coefficient `k` of x, y and z, km, for each
/// `k` (the three series are summed together).
type Segment = [[f64; 3]; COEFFS];

/// A source ephemeris fitted by Chebyshev series over a span.
pub struct ChebyshevEphemeris<E> {
    source: E,
    /// Start of the first segment, s TDB past J2000.
    from_s: f64,
    /// Segments per body.
    segments: usize,
    /// Per body of [`TABULATED`], its segments in time order.
    series: [Vec<Segment>; 6],
}

/// The series of `M` segments at one `s ∈ [−1, 1]` by Clenshaw's
/// recurrence, `bₖ = cₖ + 2s bₖ₊₁ − bₖ₊₂`, `x = c₀ + s b₁ − b₂`: the
/// 3M recurrences are independent, so summing them together keeps the
/// processor busy where one alone waits on its own chain of additions.
/// Each coordinate takes the same operations in the same order whatever
/// `M`, so its bits do not depend on which bodies are asked with it.
fn clenshaw<const M: usize>(c: [&Segment; M], s: f64) -> [[f64; 3]; M] {
    let (mut b1, mut b2) = ([[0.0; 3]; M], [[0.0; 3]; M]);
    for k in (1..COEFFS).rev() {
        let b0: [[f64; 3]; M] = core::array::from_fn(|j| core::array::from_fn(|i| c[j][k][i] + 2.0 * s * b1[j][i] - b2[j][i]));
        (b2, b1) = (b1, b0);
    }
    core::array::from_fn(|j| core::array::from_fn(|i| c[j][0][i] + s * b1[j][i] - b2[j][i]))
}

/// `θⱼ = π (j + ½)/N` of the Chebyshev–Gauss node `j` of `N = COEFFS`.
fn theta(j: usize) -> f64 {
    core::f64::consts::PI * (j as f64 + 0.5) / COEFFS as f64
}

impl<E: Ephemeris> ChebyshevEphemeris<E> {
    /// Fit `source` over whole segments covering `[from, to]`.
    pub fn fit(source: E, from: Epoch, to: Epoch) -> Result<Self, EphemerisError> {
        for t in [from.0, to.0] {
            if !t.is_finite() {
                return Err(EphemerisError::NonFiniteEpoch(t));
            }
        }
        let segments = (((to.0 - from.0) / SEGMENT_S).ceil().max(1.0)) as usize;
        // cos(k θⱼ), the same for every segment: the fit's weights.
        let weights: [[f64; COEFFS]; COEFFS] = core::array::from_fn(|k| core::array::from_fn(|j| (k as f64 * theta(j)).cos()));
        let mut series: [Vec<Segment>; 6] = Default::default();
        for (body, out) in TABULATED.iter().zip(series.iter_mut()) {
            for n in 0..segments {
                let mid = from.0 + (n as f64 + 0.5) * SEGMENT_S;
                let mut samples = [[0.0; 3]; COEFFS];
                for (j, x) in samples.iter_mut().enumerate() {
                    *x = source.position(*body, Epoch(mid + 0.5 * SEGMENT_S * theta(j).cos()))?;
                }
                out.push(core::array::from_fn(|k| {
                    core::array::from_fn(|axis| {
                        let sum: f64 = samples.iter().zip(&weights[k]).map(|(x, w)| x[axis] * w).sum();
                        sum * if k == 0 { 1.0 } else { 2.0 } / COEFFS as f64
                    })
                }));
            }
        }
        Ok(ChebyshevEphemeris { source, from_s: from.0, segments, series })
    }

    /// The segment holding `t` and `t` mapped onto it, if the table
    /// spans `t`.
    fn segment(&self, t: f64) -> Option<(usize, f64)> {
        let u = (t - self.from_s) / SEGMENT_S;
        if !(0.0..=self.segments as f64).contains(&u) {
            return None;
        }
        let n = (u.floor() as usize).min(self.segments - 1);
        Some((n, 2.0 * (u - n as f64) - 1.0))
    }

    /// Segment `n` of `body`, if tabulated.
    fn series(&self, body: Body, n: usize) -> Option<&Segment> {
        self.series.get(TABULATED.iter().position(|x| *x == body)?)?.get(n)
    }
}

impl<E: Ephemeris> Ephemeris for ChebyshevEphemeris<E> {
    fn describe(&self) -> String {
        format!("{}, tabulated over the phase", self.source.describe())
    }

    /// The source's state.
    fn state(&self, body: Body, epoch: Epoch) -> Result<BodyState, EphemerisError> {
        self.source.state(body, epoch)
    }

    /// The table's position inside its span, the source's outside.
    fn position(&self, body: Body, epoch: Epoch) -> Result<[f64; 3], EphemerisError> {
        match self.segment(epoch.0).and_then(|(n, s)| Some((self.series(body, n)?, s))) {
            Some((seg, s)) => Ok(clenshaw([seg], s)[0]),
            None => self.source.position(body, epoch),
        }
    }

    /// Up to five tabulated bodies summed together; any other request as
    /// [`Ephemeris::position`] one by one.
    fn positions(&self, bodies: &[Body], epoch: Epoch, out: &mut [[f64; 3]]) -> Result<(), EphemerisError> {
        const M: usize = 5;
        let joint = self.segment(epoch.0).and_then(|(n, s)| {
            let mut segs: [Option<&Segment>; M] = [None; M];
            for (b, seg) in bodies.iter().zip(segs.iter_mut()) {
                *seg = Some(self.series(*b, n)?);
            }
            let first = segs[0]?;
            (bodies.len() <= M && out.len() >= bodies.len()).then_some((segs.map(|x| x.unwrap_or(first)), s))
        });
        match joint {
            Some((segs, s)) => {
                for (o, x) in out.iter_mut().zip(clenshaw(segs, s)).take(bodies.len()) {
                    *o = x;
                }
                Ok(())
            }
            None => bodies.iter().zip(out.iter_mut()).try_for_each(|(b, o)| self.position(*b, epoch).map(|x| *o = x)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::ephemeris::AnalyticEphemeris;

    /// `Tₖ(s) = cos(k acos s)`: the series summed term by term, an
    /// independent check of Clenshaw's recurrence.
    #[test]
    fn clenshaw_sums_the_series() {
        let c: Segment =
            core::array::from_fn(|k| core::array::from_fn(|i| (1.0 + i as f64) / (1.0 + k as f64) * if k % 2 == 0 { 1.0 } else { -0.7 }));
        for s in [-1.0, -0.93, -0.4, 0.0, 0.17, 0.61, 0.88, 1.0] {
            let x = clenshaw([&c], s)[0];
            for (i, xi) in x.iter().enumerate() {
                let direct: f64 = c.iter().enumerate().map(|(k, ck)| ck[i] * (k as f64 * f64::acos(s)).cos()).sum();
                assert!((xi - direct).abs() < 1e-13, "axis {i} at {s}: {xi} vs {direct}");
            }
        }
    }

    /// A circular orbit at Io's radius and rate, near J2000 where an epoch
    /// of a few weeks rounds to 10⁻¹⁰ s: the table's own truncation, which
    /// the coefficient bound puts near 10⁻⁸ km. (At the tour's epochs,
    /// 10⁹ s, the epoch itself rounds to 1.2·10⁻⁷ s, 2·10⁻⁶ km of Io's
    /// motion: the floor of any ephemeris on f64 TDB seconds.)
    #[derive(Clone, Copy)]
    struct FastCircle;

    impl Ephemeris for FastCircle {
        fn state(&self, _: Body, epoch: Epoch) -> Result<BodyState, EphemerisError> {
            let (a, w) = (421_800.0, 2.0 * core::f64::consts::PI / (1.769_137_786 * 86_400.0));
            let (s, c) = (w * epoch.0).sin_cos();
            Ok([a * c, a * s, 0.1 * a * s, -a * w * s, a * w * c, 0.1 * a * w * c])
        }

        fn describe(&self) -> String {
            "a fast circle".into()
        }
    }

    /// Largest position difference between the table and its source over
    /// `days`, at points between the nodes.
    fn largest_difference<E: Ephemeris + Copy>(source: E, body: Body, from: Epoch, days: f64) -> f64 {
        let to = Epoch(from.0 + days * 86_400.0);
        let table = ChebyshevEphemeris::fit(source, from, to).unwrap();
        (0..4001)
            .map(|i| {
                let t = Epoch(from.0 + (to.0 - from.0) * f64::from(i) / 4000.0 + 0.123);
                let (a, b) = (source.position(body, t).unwrap(), table.position(body, t).unwrap());
                (0..3).map(|j| (a[j] - b[j]).abs()).fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn truncation_is_at_the_coefficient_bound_at_ios_rate() {
        let d = largest_difference(FastCircle, Body::Io, Epoch(0.0), 20.0);
        assert!(d < 2e-8, "{d} km");
    }

    /// The analytic ephemeris jitters by its rounding: the second
    /// difference over 10 ms (whose true value, `ω² a δ²`, is 10⁻⁷ km for
    /// Io) shows it. The table agrees with the source to a few times that
    /// jitter, for every body, and falls back to it outside its span.
    #[test]
    fn table_agrees_with_the_analytic_source_to_its_rounding() {
        let jitter = (0..2000)
            .map(|i| {
                let t = 9.6e8 + 1731.7 * f64::from(i);
                let x = |dt: f64| AnalyticEphemeris.position(Body::Io, Epoch(t + dt)).unwrap();
                let (a, b, c) = (x(-0.01), x(0.0), x(0.01));
                (0..3).map(|j| (a[j] - 2.0 * b[j] + c[j]).abs()).fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        assert!(jitter > 1e-6, "the source is smoother than expected: {jitter} km");
        for body in TABULATED {
            let d = largest_difference(AnalyticEphemeris, body, Epoch(9.6e8), 40.0);
            assert!(d < 4.0 * jitter, "{body:?}: {d} km against a jitter of {jitter} km");
        }
        let (from, to) = (Epoch(9.6e8), Epoch(9.6e8 + 10.0 * 86_400.0));
        let table = ChebyshevEphemeris::fit(AnalyticEphemeris, from, to).unwrap();
        let outside = Epoch(to.0 + 5.0 * 86_400.0);
        assert_eq!(table.position(Body::Io, outside), AnalyticEphemeris.position(Body::Io, outside));
        assert_eq!(table.state(Body::Io, from), AnalyticEphemeris.state(Body::Io, from));
        assert_eq!(table.position(Body::Jupiter, from), Ok([0.0; 3]));
        // Asked together, the same bits as one by one, inside the span
        // and out, with and without a body the table lacks.
        for t in [Epoch(from.0 + 3.3e5), outside] {
            for bodies in [
                &[Body::Io, Body::Europa, Body::Ganymede, Body::Callisto, Body::Sun][..],
                &[Body::Earth],
                &[Body::Sun, Body::Jupiter, Body::Io],
            ] {
                let mut joint = [[f64::NAN; 3]; 5];
                table.positions(bodies, t, &mut joint).unwrap();
                for (b, x) in bodies.iter().zip(joint) {
                    assert_eq!(x, table.position(*b, t).unwrap(), "{b:?} at {t:?}");
                }
            }
        }
    }

    #[test]
    fn a_non_finite_span_is_refused() {
        assert!(matches!(ChebyshevEphemeris::fit(AnalyticEphemeris, Epoch(f64::NAN), Epoch(0.0)), Err(EphemerisError::NonFiniteEpoch(_))));
    }
}
