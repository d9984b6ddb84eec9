//! The contact model a scene resolves to: each `[[contacts]]` rule as slots (normal, damping,
//! tangential, rolling), linear or Hertz–Mindlin, and the per-pair parameters a contact is mixed
//! with when it starts.
//!
//! A slot that is `None` carries no parameters, allocates no history and is skipped by the
//! core's law (`crate::dem::law`, whose exhaustive `match` is the registry). This module sits
//! beneath both the scene's validation, which builds these types, and the engines that run them
//! (the core, the adapters, the exact solutions), so none of them depends on another for its
//! model.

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
/// damping ratios, [`Design`]), which is what the stable step, the guards and
/// the servo need of a rule. The world's contacts take the Hertz law from [`Self::contact`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRule {
    pub kn: f64,
    pub damping: Damping,
    pub tangential: Option<Tangential>,
    pub rolling: Option<Rolling>,
    pub no_tension: bool,
    pub hertz: Option<Hertz>,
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

/// One Hertz rule: the mixed elastic constants and the damping ratios of its dashpots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hertz {
    /// 1/E* = (1−ν_a²)/E_a + (1−ν_b²)/E_b; against a rigid plane only the sphere's term.
    pub e_star: f64,
    /// 1/G* = (2−ν_a)/G_a + (2−ν_b)/G_b, G = E/(2(1+ν)) (Mindlin's, as both engines mix it).
    pub g_star: f64,
    /// c_n = 2ζ_n·√(m*·S_n), S_n = dF/dδ = 2E*√(R*δ), the normal tangent stiffness.
    pub zeta_n: f64,
    /// c_t = 2ζ_t·√(m*·k_t), while the contact sticks.
    pub zeta_t: f64,
    /// Coulomb coefficient of the Mindlin slot; `None` without a tangential slot.
    pub mu: Option<f64>,
    /// Where the rule's linear stand-in was taken (`None` while no sphere can meet it).
    pub design: Option<Design>,
    /// What the scene gave for the damping, which an engine may only express in its own form.
    pub source: DampingSource,
}

/// The scene's damping slot of a Hertz rule, as written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DampingSource {
    None,
    /// `{ model = "restitution", e, rule = "liggghts" }`.
    LiggghtsRestitution {
        e: f64,
    },
    /// `{ model = "beta", betan, betas }`.
    Beta,
    /// `{ model = "restitution", e, rule = "yade-thornton" }`: YADE's `en`.
    YadeRestitution {
        e: f64,
    },
}

/// The bounds a Hertz rule is linearised at, for the stable step and the guards: the impact
/// speed, the heaviest sphere and the largest radius of its materials, and the overlap they give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Design {
    pub speed: f64,
    pub mass: f64,
    pub radius: f64,
    pub overlap: f64,
}

/// One line per Hertz rule of a scene: its moduli and where it was linearised (`crossdem check`).
pub fn describe(rules: &[ContactRule]) -> Vec<String> {
    rules
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let h = r.hertz?;
            let at =
                match h.design {
                    Some(d) => format!(
                    "linearised at δ_max = {:.4e} m (impact speed ≤ {:.4e} m/s, m* ≤ {:.4e} kg, \
                     R* ≤ {:.4e} m): k_n = 2E*√(R*δ) = {:.4e} N/m{}",
                    d.overlap,
                    d.speed,
                    d.mass,
                    d.radius,
                    r.kn,
                    r.tangential
                        .map_or(String::new(), |t| format!(", k_t = 8G*√(R*δ) = {:.4e} N/m", t.ks))
                ),
                    None => "no sphere can meet it".to_string(),
                };
            Some(format!(
                "contacts[{i}]: E* = {:.6e} Pa, G* = {:.6e} Pa, ζ_n = {:.6}, ζ_t = {:.6}; {at}",
                h.e_star, h.g_star, h.zeta_n, h.zeta_t
            ))
        })
        .collect()
}

/// Both engines' mixing of two elastic materials: (E*, G*); `None` for a rigid side.
pub fn mix_elastic(a: (f64, f64), b: Option<(f64, f64)>) -> (f64, f64) {
    let shear = |(e, nu): (f64, f64)| e / (2.0 * (1.0 + nu));
    let compliance = |(e, nu): (f64, f64)| (1.0 - nu * nu) / e;
    let shear_compliance = |m: (f64, f64)| (2.0 - m.1) / shear(m);
    match b {
        Some(b) => (
            1.0 / (compliance(a) + compliance(b)),
            1.0 / (shear_compliance(a) + shear_compliance(b)),
        ),
        None => (1.0 / compliance(a), 1.0 / shear_compliance(a)),
    }
}

/// LIGGGHTS' damping ratio for a restitution coefficient e: its γ_n = −2√(5/6)·β·√(S_n·m*)
/// with β = ln e/√(ln²e + π²) is c_n = 2ζ·√(m*·S_n) with ζ = −√(5/6)·β (the same ζ for the
/// tangential dashpot, with k_t for S_n).
pub fn liggghts_zeta(e: f64) -> f64 {
    let l = e.ln();
    -(5.0f64 / 6.0).sqrt() * l / (l * l + std::f64::consts::PI.powi(2)).sqrt()
}

/// YADE's damping ratio for a restitution coefficient e (its Ip2 `en`): Thornton, Cummins &
/// Cleary (2013), Powder Technology 233:30–46, Eqs. (B6)–(B7) with the fit's coefficients of
/// their Table 2, α(e) = Σ h_i·e^i and β = √(1/(1 − (1+e)²·e^α) − 1), fitted for a Hertz contact
/// whose dashpot c = 2β√(m*·S_n) is clamped so that f_n ≥ 0. β(1) = 0.
pub fn thornton_beta(e: f64) -> f64 {
    const H: [f64; 10] = [
        -6.918798, -16.41105, 146.8049, -796.4559, 2928.711, -7206.864, 11494.29, -11342.18,
        6276.757, -1489.915,
    ];
    if e == 1.0 {
        return 0.0;
    }
    // Horner from the highest power, as the fit is usually written: e·(h1 + e·(h2 + …)).
    let alpha = e * H.iter().rev().fold(0.0, |acc, h| h + e * acc);
    (1.0 / (1.0 - (1.0 + e).powi(2) * alpha.exp()) - 1.0).sqrt()
}

/// The largest overlap an elastic impact at relative normal speed v reaches, from
/// ½m*v² = 2/5·k·δ^{5/2}, k = 4/3·E*√R*.
pub fn max_overlap(e_star: f64, r_star: f64, m_star: f64, v: f64) -> f64 {
    (15.0 * m_star * v * v / (16.0 * e_star * r_star.sqrt())).powf(0.4)
}

impl Hertz {
    /// The coefficients of one pair (see [`PairParams`] for what each field holds under
    /// [`PairLaw::Hertz`]), m* its reduced mass and R* its effective radius.
    pub fn pair(&self, m_eff: f64, r_eff: f64, no_tension: bool) -> PairParams {
        let sr = r_eff.sqrt();
        let sn = 2.0 * self.e_star * sr;
        let st = 8.0 * self.g_star * sr;
        PairParams {
            law: PairLaw::Hertz,
            kn: 4.0 / 3.0 * self.e_star * sr,
            cn: (self.zeta_n > 0.0).then(|| 2.0 * self.zeta_n * (m_eff * sn).sqrt()),
            no_tension,
            tangential: self.mu.map(|mu| Tangential {
                ks: st,
                cs: 2.0 * self.zeta_t * (m_eff * st).sqrt(),
                mu,
            }),
            rolling: None,
        }
    }

    /// The linear rule a Hertz rule looks like at overlap δ: the tangent stiffnesses 2E*√(R*δ)
    /// and 8G*√(R*δ), the damping ratios unchanged (they are ratios of exactly these). The
    /// stable step and the guards judge a Hertz rule by this at its largest overlap.
    pub fn linearised(
        &self,
        m_eff: f64,
        r_eff: f64,
        delta: f64,
    ) -> (f64, Damping, Option<Tangential>) {
        let s = (r_eff * delta).sqrt();
        let kn = 2.0 * self.e_star * s;
        let damping = if self.zeta_n > 0.0 {
            Damping::Ratio { zeta: self.zeta_n }
        } else {
            Damping::None
        };
        let tangential = self.mu.map(|mu| {
            let ks = 8.0 * self.g_star * s;
            Tangential {
                ks,
                cs: 2.0 * self.zeta_t * (m_eff * ks).sqrt(),
                mu,
            }
        });
        (kn, damping, tangential)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Glass on glass (Chung & Ooi test 1): E* = 25 GPa exactly, and the rigid-plane limit.
    #[test]
    fn mixing_gives_the_benchmark_moduli() {
        let glass = (48e9, 0.2);
        let (e, g) = mix_elastic(glass, Some(glass));
        assert!((e / 25e9 - 1.0).abs() < 1e-15, "{e}");
        let shear = 48e9 / 2.4;
        assert!((g / (shear / (2.0 * 1.8)) - 1.0).abs() < 1e-15, "{g}");
        let (e, g) = mix_elastic(glass, None);
        assert!((e / (48e9 / 0.96) - 1.0).abs() < 1e-15, "{e}");
        assert!((g / (shear / 1.8) - 1.0).abs() < 1e-15, "{g}");
    }

    /// YADE 2023.02a printed betan = 0.2330248577 for en = 0.5 (docs/chung-ooi.md §8).
    #[test]
    fn thornton_ratio_of_a_half() {
        let b = thornton_beta(0.5);
        assert!((b - 0.233_024_857_7).abs() < 1e-10, "{b}");
        assert_eq!(thornton_beta(1.0), 0.0);
    }

    /// β(e = 0.5) = ln 0.5/√(ln²0.5 + π²) = −0.21545 (docs/chung-ooi.md §8), ζ = √(5/6)·|β|.
    #[test]
    fn liggghts_ratio_of_a_half() {
        let z = liggghts_zeta(0.5);
        assert!((z / (5.0f64 / 6.0).sqrt() - 0.215_45).abs() < 5e-6, "{z}");
        assert_eq!(liggghts_zeta(1.0), 0.0);
    }
}
