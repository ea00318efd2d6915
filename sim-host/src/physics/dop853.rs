//! Dormand–Prince 8(5,3) with its 7th-order dense output (Hairer, Nørsett
//! & Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., §II.5
//! and §II.6; the DOP853 code of Hairer & Wanner).
//!
//! Twelve stages give the 8th-order solution (the 13th, `f(t + h, y₁)`, is
//! the first of the next step); the error estimate combines the embedded
//! 5th- and 3rd-order solutions, `err = err₅² / √(err₅² + 0.01 err₃²)`,
//! which behaves like `h⁸`; three more stages give the continuous
//! extension of order 7 used for dense output and event location.
//!
//! The state is a fixed-size `[f64; N]` (6 for a trajectory, 42 with its
//! STM): no heap inside the step loop.

// The tableau is kept at the published 30 digits, so that it can be read
// against the source; the compiler rounds each to the nearest f64.
#![allow(clippy::excessive_precision)]

/// Number of stages of the 8th-order step.
const STAGES: usize = 12;

/// Nodes `cᵢ` of the 16 stages (12 step stages, the FSAL stage, 3 dense).
const C: [f64; 16] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,
    0.1,
    0.2,
    0.777777777777777777777777777778,
];

/// The coupling coefficients `aᵢⱼ`, row `i` (stages 1..16), lower
/// triangular; row 12 holds the 8th-order weights `b`.
#[rustfmt::skip]
const A: [[f64; 16]; 16] = {
    let mut a = [[0.0; 16]; 16];
    a[1][0] = 5.26001519587677318785587544488e-2;
    a[2][0] = 1.97250569845378994544595329183e-2;
    a[2][1] = 5.91751709536136983633785987549e-2;
    a[3][0] = 2.95875854768068491816892993775e-2;
    a[3][2] = 8.87627564304205475450678981324e-2;
    a[4][0] = 2.41365134159266685502369798665e-1;
    a[4][2] = -8.84549479328286085344864962717e-1;
    a[4][3] = 9.24834003261792003115737966543e-1;
    a[5][0] = 3.7037037037037037037037037037e-2;
    a[5][3] = 1.70828608729473871279604482173e-1;
    a[5][4] = 1.25467687566822425016691814123e-1;
    a[6][0] = 3.7109375e-2;
    a[6][3] = 1.70252211019544039314978060272e-1;
    a[6][4] = 6.02165389804559606850219397283e-2;
    a[6][5] = -1.7578125e-2;
    a[7][0] = 3.70920001185047927108779319836e-2;
    a[7][3] = 1.70383925712239993810214054705e-1;
    a[7][4] = 1.07262030446373284651809199168e-1;
    a[7][5] = -1.53194377486244017527936158236e-2;
    a[7][6] = 8.27378916381402288758473766002e-3;
    a[8][0] = 6.24110958716075717114429577812e-1;
    a[8][3] = -3.36089262944694129406857109825;
    a[8][4] = -8.68219346841726006818189891453e-1;
    a[8][5] = 2.75920996994467083049415600797e1;
    a[8][6] = 2.01540675504778934086186788979e1;
    a[8][7] = -4.34898841810699588477366255144e1;
    a[9][0] = 4.77662536438264365890433908527e-1;
    a[9][3] = -2.48811461997166764192642586468;
    a[9][4] = -5.90290826836842996371446475743e-1;
    a[9][5] = 2.12300514481811942347288949897e1;
    a[9][6] = 1.52792336328824235832596922938e1;
    a[9][7] = -3.32882109689848629194453265587e1;
    a[9][8] = -2.03312017085086261358222928593e-2;
    a[10][0] = -9.3714243008598732571704021658e-1;
    a[10][3] = 5.18637242884406370830023853209;
    a[10][4] = 1.09143734899672957818500254654;
    a[10][5] = -8.14978701074692612513997267357;
    a[10][6] = -1.85200656599969598641566180701e1;
    a[10][7] = 2.27394870993505042818970056734e1;
    a[10][8] = 2.49360555267965238987089396762;
    a[10][9] = -3.0467644718982195003823669022;
    a[11][0] = 2.27331014751653820792359768449;
    a[11][3] = -1.05344954667372501984066689879e1;
    a[11][4] = -2.00087205822486249909675718444;
    a[11][5] = -1.79589318631187989172765950534e1;
    a[11][6] = 2.79488845294199600508499808837e1;
    a[11][7] = -2.85899827713502369474065508674;
    a[11][8] = -8.87285693353062954433549289258;
    a[11][9] = 1.23605671757943030647266201528e1;
    a[11][10] = 6.43392746015763530355970484046e-1;
    a[12][0] = 5.42937341165687622380535766363e-2;
    a[12][5] = 4.45031289275240888144113950566;
    a[12][6] = 1.89151789931450038304281599044;
    a[12][7] = -5.8012039600105847814672114227;
    a[12][8] = 3.1116436695781989440891606237e-1;
    a[12][9] = -1.52160949662516078556178806805e-1;
    a[12][10] = 2.01365400804030348374776537501e-1;
    a[12][11] = 4.47106157277725905176885569043e-2;
    a[13][0] = 5.61675022830479523392909219681e-2;
    a[13][6] = 2.53500210216624811088794765333e-1;
    a[13][7] = -2.46239037470802489917441475441e-1;
    a[13][8] = -1.24191423263816360469010140626e-1;
    a[13][9] = 1.5329179827876569731206322685e-1;
    a[13][10] = 8.20105229563468988491666602057e-3;
    a[13][11] = 7.56789766054569976138603589584e-3;
    a[13][12] = -8.298e-3;
    a[14][0] = 3.18346481635021405060768473261e-2;
    a[14][5] = 2.83009096723667755288322961402e-2;
    a[14][6] = 5.35419883074385676223797384372e-2;
    a[14][7] = -5.49237485713909884646569340306e-2;
    a[14][10] = -1.08347328697249322858509316994e-4;
    a[14][11] = 3.82571090835658412954920192323e-4;
    a[14][12] = -3.40465008687404560802977114492e-4;
    a[14][13] = 1.41312443674632500278074618366e-1;
    a[15][0] = -4.28896301583791923408573538692e-1;
    a[15][5] = -4.69762141536116384314449447206;
    a[15][6] = 7.68342119606259904184240953878;
    a[15][7] = 4.06898981839711007970213554331;
    a[15][8] = 3.56727187455281109270669543021e-1;
    a[15][12] = -1.39902416515901462129418009734e-3;
    a[15][13] = 2.9475147891527723389556272149;
    a[15][14] = -9.15095847217987001081870187138;
    a
};

/// `b − b̂₃`: the 3rd-order error weights (stages 1..13).
const E3: [f64; 13] = {
    let mut e = [0.0; 13];
    let mut i = 0;
    while i < STAGES {
        e[i] = A[12][i];
        i += 1;
    }
    e[0] -= 0.244094488188976377952755905512;
    e[8] -= 0.733846688281611857341361741547;
    e[11] -= 0.220588235294117647058823529412e-1;
    e
};

/// `b − b̂₅`: the 5th-order error weights (stages 1..13).
const E5: [f64; 13] = [
    0.1312004499419488073250102996e-1,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e1,
    -0.4957589496572501915214079952,
    0.1664377182454986536961530415e1,
    -0.3503288487499736816886487290,
    0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1,
    -0.2235530786388629525884427845e-1,
    0.0,
];

/// Weights of the four highest dense-output coefficients (stages 1..16).
#[rustfmt::skip]
const D: [[f64; 16]; 4] = {
    let mut d = [[0.0; 16]; 4];
    d[0][0] = -0.84289382761090128651353491142e1;
    d[0][5] = 0.56671495351937776962531783590;
    d[0][6] = -0.30689499459498916912797304727e1;
    d[0][7] = 0.23846676565120698287728149680e1;
    d[0][8] = 0.21170345824450282767155149946e1;
    d[0][9] = -0.87139158377797299206789907490;
    d[0][10] = 0.22404374302607882758541771650e1;
    d[0][11] = 0.63157877876946881815570249290;
    d[0][12] = -0.88990336451333310820698117400e-1;
    d[0][13] = 0.18148505520854727256656404962e2;
    d[0][14] = -0.91946323924783554000451984436e1;
    d[0][15] = -0.44360363875948939664310572000e1;
    d[1][0] = 0.10427508642579134603413151009e2;
    d[1][5] = 0.24228349177525818288430175319e3;
    d[1][6] = 0.16520045171727028198505394887e3;
    d[1][7] = -0.37454675472269020279518312152e3;
    d[1][8] = -0.22113666853125306036270938578e2;
    d[1][9] = 0.77334326684722638389603898808e1;
    d[1][10] = -0.30674084731089398182061213626e2;
    d[1][11] = -0.93321305264302278729567221706e1;
    d[1][12] = 0.15697238121770843886131091075e2;
    d[1][13] = -0.31139403219565177677282850411e2;
    d[1][14] = -0.93529243588444783865713862664e1;
    d[1][15] = 0.35816841486394083752465898540e2;
    d[2][0] = 0.19985053242002433820987653617e2;
    d[2][5] = -0.38703730874935176555105901742e3;
    d[2][6] = -0.18917813819516756882830838328e3;
    d[2][7] = 0.52780815920542364900561016686e3;
    d[2][8] = -0.11573902539959630126141871134e2;
    d[2][9] = 0.68812326946963000169666922661e1;
    d[2][10] = -0.10006050966910838403183860980e1;
    d[2][11] = 0.77771377980534432092869265740;
    d[2][12] = -0.27782057523535084065932004339e1;
    d[2][13] = -0.60196695231264120758267380846e2;
    d[2][14] = 0.84320405506677161018159903784e2;
    d[2][15] = 0.11992291136182789328035130030e2;
    d[3][0] = -0.25693933462703749003312586129e2;
    d[3][5] = -0.15418974869023643374053993627e3;
    d[3][6] = -0.23152937917604549567536039109e3;
    d[3][7] = 0.35763911791061412378285349910e3;
    d[3][8] = 0.93405324183624310003907691704e2;
    d[3][9] = -0.37458323136451633156875139351e2;
    d[3][10] = 0.10409964950896230045147246184e3;
    d[3][11] = 0.29840293426660503123344363579e2;
    d[3][12] = -0.43533456590011143754432175058e2;
    d[3][13] = 0.96324553959188282948394950600e2;
    d[3][14] = -0.39177261675615439165231486172e2;
    d[3][15] = -0.14972683625798562581422125276e3;
    d
};

/// A first-order system `y' = f(t, y)`.
pub trait Ode<const N: usize> {
    /// What can stop an evaluation (e.g. an epoch outside the ephemeris).
    type Error;
    /// Write `f(t, y)` into `dy`.
    fn rhs(&self, t: f64, y: &[f64; N], dy: &mut [f64; N]) -> Result<(), Self::Error>;
}

/// Step-size control settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tolerances {
    /// Relative tolerance per component, > 0.
    pub rtol: f64,
    /// Absolute tolerance per component (in the component's unit), > 0.
    pub atol: f64,
    /// Components `0..error_components` enter the error norm (all when
    /// it is `N` or more). The default, 6, controls the spacecraft state
    /// and lets its STM ride on the same steps: at rtol 1e-12 over a 14-day
    /// leg through a Europa flyby that gives det Φ − 1 ≈ 4e-12, while
    /// controlling all 42 components at that tolerance meets the rounding
    /// floor of the error estimate and multiplies the steps twentyfold.
    pub error_components: usize,
    /// Largest step, s (finite, so that settings files stay plain JSON).
    pub h_max: f64,
    /// Steps allowed before giving up.
    pub max_steps: usize,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances { rtol: 1e-12, atol: 1e-12, error_components: 6, h_max: 30.0 * 86_400.0, max_steps: 1_000_000 }
    }
}

/// Why an integration stopped early.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IntegrationError<E> {
    /// A tolerance is not finite and positive, or the interval is not finite.
    #[error("bad integration setting: {0}")]
    BadSetting(&'static str),
    /// A state component became NaN or infinite.
    #[error("the state became non-finite at t = {t} s")]
    NonFinite {
        /// Epoch, s.
        t: f64,
    },
    /// The step size fell below rounding of `t`.
    #[error("step size underflow at t = {t} s")]
    StepUnderflow {
        /// Epoch, s.
        t: f64,
    },
    /// More than `max_steps` steps.
    #[error("more than {0} steps")]
    TooManySteps(usize),
    /// The right-hand side refused.
    #[error("dynamics: {0}")]
    Rhs(E),
}

/// The continuous extension of one accepted step over `[t, t + h]`.
#[derive(Debug, Clone)]
pub struct DenseStep<const N: usize> {
    /// Start of the step.
    pub t: f64,
    /// Signed step.
    pub h: f64,
    rcont: [[f64; N]; 8],
}

impl<const N: usize> DenseStep<N> {
    /// End of the step.
    pub fn t_end(&self) -> f64 {
        self.t + self.h
    }

    /// The state at `t` (inside the step), order 7:
    /// `y(θ) = r₀ + θ(r₁ + θ₁(r₂ + θ(r₃ + θ₁(r₄ + θ(r₅ + θ₁(r₆ + θ r₇))))))`,
    /// `θ = (t − t₀)/h`, `θ₁ = 1 − θ`.
    pub fn state_at(&self, t: f64) -> [f64; N] {
        let s = (t - self.t) / self.h;
        let s1 = 1.0 - s;
        let r = &self.rcont;
        core::array::from_fn(|i| {
            let inner = r[4][i] + s * (r[5][i] + s1 * (r[6][i] + s * r[7][i]));
            r[0][i] + s * (r[1][i] + s1 * (r[2][i] + s * (r[3][i] + s1 * inner)))
        })
    }
}

/// What the observer of [`integrate`] asks after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// Stop at the end of this step.
    Stop,
}

/// Statistics of an integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations.
    pub evaluations: usize,
}

fn bad<E>(ok: bool, what: &'static str) -> Result<(), IntegrationError<E>> {
    if ok {
        Ok(())
    } else {
        Err(IntegrationError::BadSetting(what))
    }
}

/// Integrate from `(t0, y0)` to `t1` (either direction), calling `observe`
/// with the dense output of every accepted step. Returns `(t, y)` where it
/// ended (`t1`, or the end of the step where `observe` stopped) and the
/// statistics.
pub fn integrate<const N: usize, O: Ode<N>>(
    ode: &O,
    t0: f64,
    y0: &[f64; N],
    t1: f64,
    tol: &Tolerances,
    mut observe: impl FnMut(&DenseStep<N>) -> Control,
) -> Result<(f64, [f64; N], Stats), IntegrationError<O::Error>> {
    bad(tol.rtol.is_finite() && tol.rtol > 0.0, "rtol must be finite and > 0")?;
    bad(tol.atol.is_finite() && tol.atol > 0.0, "atol must be finite and > 0")?;
    bad(tol.h_max > 0.0, "h_max must be > 0")?;
    bad(t0.is_finite() && t1.is_finite(), "interval ends must be finite")?;
    bad(y0.iter().all(|v| v.is_finite()), "initial state must be finite")?;
    let mut stats = Stats::default();
    let dir = if t1 >= t0 { 1.0 } else { -1.0 };
    let (mut t, mut y) = (t0, *y0);
    if t0 == t1 {
        return Ok((t, y, stats));
    }
    let ncheck = tol.error_components.min(N);
    let mut k = [[0.0; N]; 16];
    ode.rhs(t, &y, &mut k[0]).map_err(IntegrationError::Rhs)?;
    stats.evaluations += 1;
    let mut h = dir * initial_step(&y, &k[0], tol, (t1 - t0).abs(), ncheck);
    loop {
        if stats.steps >= tol.max_steps {
            return Err(IntegrationError::TooManySteps(tol.max_steps));
        }
        let remaining = t1 - t;
        let last = (h.abs() >= remaining.abs()) || (remaining.abs() - h.abs()).abs() <= 1e-12 * remaining.abs();
        if last {
            h = remaining;
        }
        if h.abs() <= 4.0 * f64::EPSILON * t.abs().max(1.0) {
            if last {
                // What is left is below the rounding of t (a stop a hair
                // past a leg's restart at a periapsis): one Euler step on
                // k[0] = f(t, y), exact to O(h²), which at h < 1 µs is far
                // below any tolerance.
                for (yi, fi) in y.iter_mut().zip(&k[0]) {
                    *yi += h * fi;
                }
                return Ok((t1, y, stats));
            }
            return Err(IntegrationError::StepUnderflow { t });
        }
        let y_new = rk_step(ode, t, &y, h, &mut k).map_err(IntegrationError::Rhs)?;
        stats.evaluations += STAGES;
        if !y_new.iter().all(|v| v.is_finite()) {
            return Err(IntegrationError::NonFinite { t });
        }
        let err = error_norm(&k, &y, &y_new, h, tol, ncheck);
        if err <= 1.0 {
            stats.steps += 1;
            let dense = dense_output(ode, &mut k, t, h, &y, &y_new).map_err(IntegrationError::Rhs)?;
            stats.evaluations += 3;
            t = if last { t1 } else { t + h };
            y = y_new;
            k[0] = k[STAGES];
            let control = observe(&dense);
            if last || control == Control::Stop {
                return Ok((t, y, stats));
            }
            let fac = if err == 0.0 { 6.0 } else { (0.9 * err.powf(-1.0 / 8.0)).clamp(1.0 / 3.0, 6.0) };
            h = dir * (h.abs() * fac).min(tol.h_max);
        } else {
            stats.rejected += 1;
            let fac = (0.9 * err.powf(-1.0 / 8.0)).clamp(0.2, 1.0);
            h *= fac;
        }
    }
}

/// One step from `(t, y)` with `k[0] = f(t, y)` given: stages 2..12, the
/// 8th-order solution `y₁`, and the FSAL stage `k[12] = f(t + h, y₁)`.
fn rk_step<const N: usize, O: Ode<N>>(ode: &O, t: f64, y: &[f64; N], h: f64, k: &mut [[f64; N]; 16]) -> Result<[f64; N], O::Error> {
    let mut y_new = [0.0; N];
    for s in 1..=STAGES {
        let mut ys = *y;
        for (j, kj) in k.iter().enumerate().take(s) {
            let a = A[s][j];
            if a != 0.0 {
                for i in 0..N {
                    ys[i] += h * a * kj[i];
                }
            }
        }
        if s == STAGES {
            y_new = ys;
        }
        ode.rhs(t + C[s] * h, &ys, &mut k[s])?;
    }
    Ok(y_new)
}

/// Integrate with a given sequence of signed steps and no step-size
/// control: the same discrete map as an adaptive run that took these
/// steps, so finite differences of it isolate the variational equations
/// from the controller's run-to-run noise.
pub fn integrate_steps<const N: usize, O: Ode<N>>(ode: &O, t0: f64, y0: &[f64; N], steps: &[f64]) -> Result<[f64; N], O::Error> {
    let mut k = [[0.0; N]; 16];
    let (mut t, mut y) = (t0, *y0);
    ode.rhs(t, &y, &mut k[0])?;
    for &h in steps {
        y = rk_step(ode, t, &y, h, &mut k)?;
        t += h;
        k[0] = k[STAGES];
    }
    Ok(y)
}

/// Hairer's error norm of DOP853: with `sᵢ = atol + rtol max(|yᵢ|, |y₁ᵢ|)`,
/// `e₅ = Σ E5 k / s`, `e₃ = Σ E3 k / s`,
/// `err = |h| ‖e₅‖² / √(n (‖e₅‖² + 0.01 ‖e₃‖²))`.
fn error_norm<const N: usize>(k: &[[f64; N]; 16], y: &[f64; N], y_new: &[f64; N], h: f64, tol: &Tolerances, n: usize) -> f64 {
    let (mut e5, mut e3) = (0.0, 0.0);
    for i in 0..n {
        let sc = tol.atol + tol.rtol * y[i].abs().max(y_new[i].abs());
        let (mut a5, mut a3) = (0.0, 0.0);
        for s in 0..=STAGES {
            a5 += E5[s] * k[s][i];
            a3 += E3[s] * k[s][i];
        }
        e5 += (a5 / sc) * (a5 / sc);
        e3 += (a3 / sc) * (a3 / sc);
    }
    if e5 == 0.0 && e3 == 0.0 {
        return 0.0;
    }
    h.abs() * e5 / (n as f64 * (e5 + 0.01 * e3)).sqrt()
}

/// The first step: Hairer's heuristic `h = 0.01 ‖y‖/‖f‖` in the scaled
/// norm, capped by the interval and `h_max`.
fn initial_step<const N: usize>(y: &[f64; N], f: &[f64; N], tol: &Tolerances, span: f64, n: usize) -> f64 {
    let (mut dy, mut df) = (0.0, 0.0);
    for i in 0..n {
        let sc = tol.atol + tol.rtol * y[i].abs();
        dy += (y[i] / sc).powi(2);
        df += (f[i] / sc).powi(2);
    }
    let h = if dy < 1e-10 || df < 1e-10 { 1e-6 } else { 0.01 * (dy / df).sqrt() };
    h.min(span).min(tol.h_max)
}

/// The three extra stages and the eight dense-output coefficients.
fn dense_output<const N: usize, O: Ode<N>>(
    ode: &O,
    k: &mut [[f64; N]; 16],
    t: f64,
    h: f64,
    y: &[f64; N],
    y_new: &[f64; N],
) -> Result<DenseStep<N>, O::Error> {
    for s in 13..16 {
        let mut ys = *y;
        for j in 0..s {
            let a = A[s][j];
            if a != 0.0 {
                for i in 0..N {
                    ys[i] += h * a * k[j][i];
                }
            }
        }
        ode.rhs(t + C[s] * h, &ys, &mut k[s])?;
    }
    let mut r = [[0.0; N]; 8];
    for i in 0..N {
        let ydiff = y_new[i] - y[i];
        let bspl = h * k[0][i] - ydiff;
        r[0][i] = y[i];
        r[1][i] = ydiff;
        r[2][i] = bspl;
        r[3][i] = ydiff - h * k[STAGES][i] - bspl;
        for (row, d) in D.iter().enumerate() {
            r[4 + row][i] = h * (0..16).map(|s| d[s] * k[s][i]).sum::<f64>();
        }
    }
    Ok(DenseStep { t, h, rcont: r })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The order conditions of the 8th-order weights up to order 8 along
    /// the "bushy" trees `Σ bᵢ cᵢ^(q−1) = 1/q`, and row sums `Σⱼ aᵢⱼ = cᵢ`:
    /// a typo in the transcribed tableau breaks one of them.
    #[test]
    fn tableau_satisfies_its_order_conditions() {
        for (i, row) in A.iter().enumerate() {
            let s: f64 = row.iter().sum();
            assert!((s - C[i]).abs() < 1e-14, "row {i}: Σa = {s}, c = {}", C[i]);
        }
        for q in 1..=8 {
            let s: f64 = (0..STAGES).map(|i| A[12][i] * C[i].powi(q - 1)).sum();
            assert!((s - 1.0 / q as f64).abs() < 1e-14, "q = {q}: {s}");
        }
        // Σ bᵢ aᵢⱼ cⱼ = 1/6 (the order-3 tall tree).
        let s: f64 = (0..STAGES).map(|i| A[12][i] * (0..i).map(|j| A[i][j] * C[j]).sum::<f64>()).sum();
        assert!((s - 1.0 / 6.0).abs() < 1e-14);
        // The error weights annihilate constants (the estimates are consistent).
        assert!(E5.iter().sum::<f64>().abs() < 1e-14);
        assert!(E3.iter().sum::<f64>().abs() < 1e-14);
    }

    struct Oscillator;
    impl Ode<2> for Oscillator {
        type Error = ();
        fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2]) -> Result<(), ()> {
            *dy = [y[1], -y[0]];
            Ok(())
        }
    }

    #[test]
    fn harmonic_oscillator_to_tolerance_and_dense_output_order() {
        let tol = Tolerances { rtol: 1e-12, atol: 1e-12, ..Tolerances::default() };
        let mut worst: f64 = 0.0;
        let (t, y, stats) = integrate(&Oscillator, 0.0, &[1.0, 0.0], 20.0, &tol, |d| {
            for q in 1..10 {
                let tq = d.t + d.h * q as f64 / 10.0;
                let s = d.state_at(tq);
                worst = worst.max((s[0] - tq.cos()).abs()).max((s[1] + tq.sin()).abs());
            }
            Control::Continue
        })
        .unwrap();
        assert_eq!(t, 20.0);
        assert!((y[0] - 20f64.cos()).abs() < 1e-10 && (y[1] + 20f64.sin()).abs() < 1e-10, "{y:?}");
        assert!(worst < 1e-9, "dense output error {worst}");
        assert!(stats.steps < 200, "{stats:?}");
        // Backward.
        let (_, yb, _) = integrate(&Oscillator, 20.0, &y, 0.0, &tol, |_| Control::Continue).unwrap();
        assert!((yb[0] - 1.0).abs() < 1e-10 && yb[1].abs() < 1e-10);
    }

    #[test]
    fn bad_settings_are_refused() {
        let tol = Tolerances { rtol: 0.0, ..Tolerances::default() };
        assert!(matches!(integrate(&Oscillator, 0.0, &[1.0, 0.0], 1.0, &tol, |_| Control::Continue), Err(IntegrationError::BadSetting(_))));
        let tol = Tolerances::default();
        assert!(matches!(
            integrate(&Oscillator, 0.0, &[f64::NAN, 0.0], 1.0, &tol, |_| Control::Continue),
            Err(IntegrationError::BadSetting(_))
        ));
    }

    /// An interval below the rounding of t (10⁻⁷ s at t = 10⁹ s, the
    /// ulp is 1.2·10⁻⁷) is one Euler step, not an underflow: the oscillator
    /// moves by h·ẏ, exact to h²/2 = 5·10⁻¹⁵.
    #[test]
    fn an_interval_below_the_rounding_of_t_is_one_euler_step() {
        let t0 = 1e9;
        let t1 = t0 + 1e-7;
        assert!(t1 > t0);
        let (t, y, _) = integrate(&Oscillator, t0, &[1.0, 0.5], t1, &Tolerances::default(), |_| Control::Continue).unwrap();
        assert_eq!(t, t1);
        let h = t1 - t0;
        assert!((y[0] - (1.0 + 0.5 * h)).abs() < 1e-14 && (y[1] - (0.5 - h)).abs() < 1e-14, "{y:?}");
    }
}
