//! Contact model slots, resolved from the scene: normal, damping, tangential, rolling.
//!
//! A rule is a struct of slots; a slot that is `None` carries no parameters, allocates no history
//! and is skipped by [`super::law`]. The exhaustive `match` in the law is the registry.

/// Normal damping as the scene gives it; turned into an absolute c_n when a contact starts,
/// because the ratio form needs the masses of the pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Damping {
    None,
    Ratio { zeta: f64 },
    Absolute { cn: f64 },
}

impl Damping {
    /// The absolute normal damping coefficient of a pair of reduced mass `m_eff` under
    /// stiffness `kn`, c_n = 2ζ√(m*·k_n) for a ratio: the one place it is written (the core's
    /// contacts, the servo's response, the exact drop and the YADE mapping all take it from
    /// here, so they cannot drift apart). `None` without a dashpot.
    pub fn cn(&self, m_eff: f64, kn: f64) -> Option<f64> {
        match *self {
            Damping::None => None,
            Damping::Ratio { zeta } => Some(2.0 * zeta * (m_eff * kn).sqrt()),
            Damping::Absolute { cn } => Some(cn),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tangential {
    pub ks: f64,
    pub cs: f64,
    pub mu: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rolling {
    /// `None`: k_s·R*² of the pair, fixed when the contact starts.
    pub kr: Option<f64>,
    pub mu_r: f64,
}

/// One `[[contacts]]` rule after validation.
///
/// A Hertz rule carries its law in `hertz`; its `kn`, `damping` and `tangential` are then the
/// linearisation at the largest overlap the scene can reach (the tangent stiffnesses and their
/// damping ratios, `crate::dem::hertz::design`), which is what the stable step, the guards and
/// the servo need of a rule. The world's contacts take the Hertz law from [`Self::contact`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRule {
    pub kn: f64,
    pub damping: Damping,
    pub tangential: Option<Tangential>,
    pub rolling: Option<Rolling>,
    pub no_tension: bool,
    pub hertz: Option<super::hertz::Hertz>,
}

/// Which law a contact runs; it sits in [`PairParams`]' padding, so the linear contact record
/// does not grow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PairLaw {
    #[default]
    Linear,
    /// [`PairParams`] holds the Hertz–Mindlin coefficients (see [`ContactRule::contact`]).
    Hertz,
}

/// Per-pair parameters, mixed once when a contact starts (rapier's "per-pair parameters").
///
/// Under [`PairLaw::Hertz`] the same fields hold the coefficients of the overlap powers, so that
/// the contact record keeps its size: `kn` is k with f_n = k·δ^{3/2}, `cn` is c with
/// c_n = c·δ^{1/4}, `tangential.ks` is k with k_t = k·√δ and `tangential.cs` is c with
/// c_t = c·δ^{1/4}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairParams {
    pub law: PairLaw,
    pub kn: f64,
    /// Absolute normal damping coefficient, N·s/m; `None` when the rule has no damping slot.
    pub cn: Option<f64>,
    pub no_tension: bool,
    pub tangential: Option<Tangential>,
    pub rolling: Option<RollingParams>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollingParams {
    pub kr: f64,
    /// μ_r·R*: the torque cap is this times f_n.
    pub cap_arm: f64,
}

impl ContactRule {
    /// Mixes the rule for a pair of reduced mass `m_eff` and rolling radius `r_eff`.
    pub fn mix(&self, m_eff: f64, r_eff: f64) -> PairParams {
        let cn = self.damping.cn(m_eff, self.kn);
        let rolling = self.rolling.map(|r| RollingParams {
            kr: r.kr.unwrap_or_else(|| {
                // Validation guarantees a tangential slot when k_r is derived from k_s.
                self.tangential.map(|t| t.ks).unwrap_or(0.0) * r_eff * r_eff
            }),
            cap_arm: r.mu_r * r_eff,
        });
        PairParams {
            law: PairLaw::Linear,
            kn: self.kn,
            cn,
            no_tension: self.no_tension,
            tangential: self.tangential,
            rolling,
        }
    }
}

impl ContactRule {
    /// The parameters a contact of this rule runs with: [`Self::mix`] for a linear rule, the
    /// Hertz–Mindlin coefficients of the pair for a Hertz rule.
    pub fn contact(&self, m_eff: f64, r_eff: f64) -> PairParams {
        match &self.hertz {
            None => self.mix(m_eff, r_eff),
            Some(h) => h.pair(m_eff, r_eff, self.no_tension),
        }
    }
}

/// Reduced mass of a pair; a fixed plane has infinite mass, so m* = m.
pub fn reduced_mass(ma: f64, mb: Option<f64>) -> f64 {
    match mb {
        Some(mb) => ma * mb / (ma + mb),
        None => ma,
    }
}

/// Rolling radius R* of a pair; r for a plane.
pub fn rolling_radius(ra: f64, rb: Option<f64>) -> f64 {
    match rb {
        Some(rb) => ra * rb / (ra + rb),
        None => ra,
    }
}
