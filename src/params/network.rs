//! Torsional networks (the `driveline` system): their description, validation and the
//! matrices of their condensation; `model::network` builds the harmonic-balance operators,
//! the recovery and the state equations from them.
//!
//! Torsional networks: N inertias joined by springs, viscous dampers and nf dry-friction
//! interfaces (clutches), driven by torques with a mean and engine orders. The paper's idea of
//! section 5.1 (after eq. 21e), that the characteristic matrix "can be extended to a linear
//! sub-system of very large dimension", made exact: harmonic by harmonic the linear network
//! condenses onto its interfaces, and the harmonic balance is solved in the nf slip velocities
//! alone, with the same AFT, friction Jacobian and kernel as the paper's one-interface systems.
//!
//! **Equations.** With θ the N angles (θ of ground is 0), mass matrix M = diag(I), damping C
//! and stiffness K assembled from the springs, and the interface matrix B (N × nf; column j has
//! +1 at clutch j's first end a and −1 at its second end b),
//!
//! ```text
//!     M·θ'' + C·θ' + K·θ = T(t) − B·F(u),     u = Bᵀ·θ'  (the slips),   F_j = T_sf,j·f_j(u_j)
//! ```
//!
//! with T(t) = mean + Σ amplitude·sin(order·ω·t + phase) at each torque's inertia.
//!
//! **Condensation, harmonic n ≥ 1** (w = nΩ, Z = K − w²M + iwC, e^{iwt} acting on s + ic as in
//! [`crate::model::Operators`]). Write θ = Ψ·δ + Φ·φ with δ = Bᵀθ the interface twists, Ψ = B(BᵀB)⁻¹
//! and Φ a basis of null(Bᵀ) (the network with every clutch stuck: one column per group of
//! inertias the clutches join, which keeps ΦᵀZΦ as sparse as the network). Then
//! Φᵀ·Z·Φ·φ = Φᵀ(T − Z·Ψ·δ), since ΦᵀB = 0, and Ψᵀ of the equations gives the clutch torques:
//!
//! ```text
//!     F = Q_n − Ẑ_n·δ,   Ẑ_n = ΨᵀZΨ − ΨᵀZΦ (ΦᵀZΦ)⁻¹ ΦᵀZΨ,   Q_n = ΨᵀT_n − ΨᵀZΦ (ΦᵀZΦ)⁻¹ ΦᵀT_n
//! ```
//!
//! so with the slip velocity U = iw·δ the residue of the harmonic balance is, per harmonic,
//! R_n = (Ẑ_n/(iw))·U_n + F_n − Q_n: an nf×nf complex block A_n = Ẑ_n/(iw), M_n = diag(T_sf),
//! P = 1. Only ΦᵀZΦ, the dynamic stiffness of the stuck network ((N − nf) square), is
//! factorised, once per harmonic and Ω, and reused by every Newton step. For the paper's
//! system this is exactly eq. (26) divided by its M: A = I1ΩD/(1 + I1Ω²D²H⁻¹).
//!
//! **The mean (n = 0).** A part of the network tied to ground only through dampers or clutches
//! may turn at a mean speed. θ(t) = θ0 + v0·t + periodic needs K·v0 = 0, so v0 = N0·w with N0
//! the indicator columns of the floating stiffness components (those that no spring path ties
//! to ground), and the mean balance projected on them is Cw·w + Gᵀ·F0 = N0ᵀT0 with
//! Cw = N0ᵀCN0, G = BᵀN0 and the mean slips u0 = G·w. Eliminating w, the pairs (u0, F0) that
//! solve it are the nf-dimensional set Y1ᵀGᵀF0 − Y2ᵀu0 = Y1ᵀN0ᵀT0, with [Y1; Y2] an orthonormal
//! basis of the left null space of [Cw; G]. The paper's i1 floats with no damper: R0 = F0 − T_m
//! exactly as its eq. (26) at n = 0; Den Hartog's mass is grounded by its spring: R0 = u0.
//! A floating mode that neither a damper nor a clutch reaches (null(Cw) ∩ null(G)) has an
//! arbitrary mean speed, taken as 0; if a net mean torque acts on it there is no periodic
//! steady state and the network is refused.

use crate::error::InvalidInput;
use crate::params::FrictionKind;
use nalgebra::{DMatrix, DVector};
use rustfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The reserved name of the fixed reference (θ = 0).
pub const GROUND: &str = "ground";

/// σ of a clutch whose case gives none: the paper's value (eq. 31).
pub const DEFAULT_SIGMA: f64 = 50.0;

/// `[[inertia]]` of a case file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertiaSpec {
    /// The inertia's name (unique among all elements; not `ground`).
    pub name: String,
    /// Its moment of inertia, > 0.
    pub inertia: f64,
}

/// `[[spring]]` of a case file: a spring and/or viscous damper between two nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringSpec {
    /// The element's name.
    pub name: String,
    /// Its two ends [a, b] (inertia names or `ground`); the twist is θa − θb.
    pub between: Vec<String>,
    /// Stiffness k ≥ 0 (0: a pure damper).
    #[serde(default)]
    pub stiffness: f64,
    /// Viscous damping c ≥ 0.
    #[serde(default)]
    pub damping: f64,
}

/// `[[clutch]]` of a case file: a dry-friction interface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClutchSpec {
    /// The element's name.
    pub name: String,
    /// Its two ends [a, b]; the slip is θa' − θb', and the clutch puts −F on a and +F on b.
    pub between: Vec<String>,
    /// T_sf, the saturation (capacity) torque, > 0.
    pub capacity: f64,
    /// `tanh` (eq. 31) or `decaying` (eq. 40); tanh when absent.
    #[serde(default)]
    pub friction: Option<String>,
    /// σ of eq. (31)/(40), > 0 ([`DEFAULT_SIGMA`] when absent).
    #[serde(default)]
    pub sigma: Option<f64>,
    /// μk of the decaying law, in (0, 1].
    #[serde(default, alias = "mu-k")]
    pub mu_k: Option<f64>,
    /// α of the decaying law, ≥ 0.
    #[serde(default)]
    pub alpha: Option<f64>,
}

/// One engine order of a torque: amplitude·sin(order·ω·t + phase).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrderSpec {
    /// The order, an integer in 1..=harmonics.
    pub order: i64,
    /// The amplitude, ≥ 0.
    pub amplitude: f64,
    /// The phase in radians.
    #[serde(default)]
    pub phase: f64,
}

/// `[[torque]]` of a case file: T(t) = mean + Σ amplitude·sin(order·ω·t + phase) at one inertia.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueSpec {
    /// The element's name.
    pub name: String,
    /// The inertia it acts on.
    pub at: String,
    /// The mean torque.
    #[serde(default)]
    pub mean: f64,
    /// The engine orders.
    #[serde(default)]
    pub orders: Vec<OrderSpec>,
}

/// A network as a case file writes it: the four element lists, names unresolved.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NetworkSpec {
    /// `[[inertia]]`.
    #[serde(default)]
    pub inertia: Vec<InertiaSpec>,
    /// `[[spring]]`.
    #[serde(default)]
    pub spring: Vec<SpringSpec>,
    /// `[[clutch]]`.
    #[serde(default)]
    pub clutch: Vec<ClutchSpec>,
    /// `[[torque]]`.
    #[serde(default)]
    pub torque: Vec<TorqueSpec>,
}

/// A node: ground or an inertia (by its index in file order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Node {
    /// The fixed reference.
    Ground,
    /// Inertia i.
    Inertia(usize),
}

impl Node {
    /// The inertia's index, or `None` for ground.
    pub fn index(self) -> Option<usize> {
        match self {
            Node::Ground => None,
            Node::Inertia(i) => Some(i),
        }
    }
}

/// A spring and/or damper, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Spring {
    /// Its name.
    pub name: String,
    /// Its ends [a, b].
    pub ends: [Node; 2],
    /// k.
    pub stiffness: f64,
    /// c.
    pub damping: f64,
}

/// A clutch, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Clutch {
    /// Its name.
    pub name: String,
    /// Its ends [a, b].
    pub ends: [Node; 2],
    /// T_sf.
    pub capacity: f64,
    /// Its law, of unit saturation: F = T_sf·f(u).
    pub law: ClutchLaw,
}

/// A clutch's friction law of unit saturation (eq. 31 or 40), resolved; `model::Law::of_clutch`
/// evaluates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClutchLaw {
    /// tanh or decaying.
    pub kind: FrictionKind,
    /// σ.
    pub sigma: f64,
    /// μk (1 for tanh).
    pub mu_k: f64,
    /// α (0 for tanh).
    pub alpha: f64,
}

/// A torque, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Torque {
    /// Its name.
    pub name: String,
    /// The inertia it acts on.
    pub at: usize,
    /// The mean.
    pub mean: f64,
    /// (order, amplitude, phase).
    pub orders: Vec<(usize, f64, f64)>,
}

/// A validated network with its condensation data (see the module doc).
#[derive(Debug, Clone)]
pub struct Network {
    /// What it was built from (names, as the case gave them, σ filled in).
    pub spec: NetworkSpec,
    /// The inertias' names, in file order.
    pub inertia_names: Vec<String>,
    /// The inertias' moments.
    pub inertias: Vec<f64>,
    /// The springs and dampers.
    pub springs: Vec<Spring>,
    /// The clutches (the interfaces, in file order).
    pub clutches: Vec<Clutch>,
    /// The torques.
    pub torques: Vec<Torque>,
    pub(crate) reduced: Arc<Reduced>,
}

impl PartialEq for Network {
    fn eq(&self, other: &Self) -> bool {
        self.spec == other.spec
    }
}

/// The matrices of the condensation, built once per network.
#[derive(Debug)]
pub(crate) struct Reduced {
    pub(crate) n: usize,
    pub(crate) nf: usize,
    pub(crate) k: DMatrix<f64>,
    pub(crate) c: DMatrix<f64>,
    pub(crate) b: DMatrix<f64>,
    /// Ψ = B(BᵀB)⁻¹, N × nf.
    pub(crate) psi: DMatrix<f64>,
    /// Φ, N × (N − nf), the merge basis of null(Bᵀ) ([`Network::merge_basis`]), its columns
    /// in the order of the narrower band ([`band_order`]).
    pub(crate) phi: DMatrix<f64>,
    /// Projections X_pq = pᵀ·X·q of K, C and M (p, q ∈ {Φ, Ψ}).
    pub(crate) proj: [[DMatrix<f64>; 3]; 4],
    /// Φᵀ·T_n and Ψᵀ·T_n for every excited order n (index n − 1), as (re, im) pairs.
    pub(crate) t_phi: Vec<Vec<(f64, f64)>>,
    /// Ψᵀ·T_n.
    pub(crate) t_psi: Vec<Vec<(f64, f64)>>,
    /// The lower and upper bandwidths of the stuck network's ΦᵀZΦ (the merge basis keeps a
    /// chain tridiagonal, so its factorisation costs O(N) per harmonic).
    pub(crate) band: (usize, usize),
    /// The projections packed for the per-harmonic solve ([`Packed`]).
    pub(crate) packed: Packed,
    /// n = 0: A0, M0 (nf × nf, M0 without the capacities) and Q0.
    pub(crate) a0: DMatrix<f64>,
    pub(crate) m0: DMatrix<f64>,
    pub(crate) q0: DVector<f64>,
    /// Mean recovery: N0' (N × r'), S' = [Cw'; G'] and its least-squares inverse, T0.
    pub(crate) n0: DMatrix<f64>,
    pub(crate) s_pinv: DMatrix<f64>,
    pub(crate) g_red: DMatrix<f64>,
    pub(crate) t0w: DVector<f64>,
    pub(crate) t0: DVector<f64>,
    pub(crate) k_pinv: DMatrix<f64>,
    /// Stiffness component of each inertia (ground's is `usize::MAX` when reached).
    pub(crate) component: Vec<usize>,
    /// Whether each inertia's component is tied to ground by a spring.
    pub(crate) grounded: Vec<bool>,
}

/// K, C and M of the condensation's blocks packed flat for the per-harmonic solve: ΦᵀXΦ in
/// band storage (row i holds columns i − lo ..= i + lo + hi, the room partial pivoting needs),
/// ΦᵀXΨ (m × nf), ΨᵀXΦ (nf × m) and ΨᵀXΨ (nf × nf) row-major. Index 0, 1, 2: K, C, M.
#[derive(Debug, Default)]
pub(crate) struct Packed {
    /// Entries per band row: lo + (lo + hi) + 1.
    pub(crate) width: usize,
    pub(crate) ff: [Vec<f64>; 3],
    pub(crate) fp: [Vec<f64>; 3],
    pub(crate) pf: [Vec<f64>; 3],
    pub(crate) pp: [Vec<f64>; 3],
    /// The entries e = i·m + r of ΨᵀXΦ that K, C or M makes nonzero (the inertias next to
    /// the clutches), in order: the condensation's last product visits only these.
    pub(crate) pf_nonzero: Vec<usize>,
}

impl Packed {
    fn new(proj: &[[DMatrix<f64>; 3]; 4], (lo, hi): (usize, usize)) -> Packed {
        let m = proj[PROJ_PHI_PHI][0].nrows();
        let width = 2 * lo + hi + 1;
        let ff = std::array::from_fn(|x| {
            let a = &proj[PROJ_PHI_PHI][x];
            let mut v = vec![0.0; m * width];
            for i in 0..m {
                for j in i.saturating_sub(lo)..(i + hi + 1).min(m) {
                    v[i * width + j + lo - i] = a[(i, j)];
                }
            }
            v
        });
        let flat = |which: usize| -> [Vec<f64>; 3] {
            std::array::from_fn(|x| {
                let a = &proj[which][x];
                (0..a.nrows())
                    .flat_map(|i| (0..a.ncols()).map(move |j| a[(i, j)]))
                    .collect()
            })
        };
        let pf = flat(PROJ_PSI_PHI);
        let pf_nonzero = (0..pf[0].len())
            .filter(|&e| pf.iter().any(|x| x[e] != 0.0))
            .collect();
        Packed {
            width,
            ff,
            fp: flat(PROJ_PHI_PSI),
            pf,
            pp: flat(PROJ_PSI_PSI),
            pf_nonzero,
        }
    }
}

pub(crate) const PROJ_PHI_PHI: usize = 0;
pub(crate) const PROJ_PHI_PSI: usize = 1;
pub(crate) const PROJ_PSI_PHI: usize = 2;
pub(crate) const PROJ_PSI_PSI: usize = 3;

fn bad(field: String, value: impl ToString, allowed: &str) -> InvalidInput {
    InvalidInput::new(field, value, allowed)
}

struct UnionFind(Vec<usize>);
impl UnionFind {
    fn find(&mut self, i: usize) -> usize {
        let mut r = i;
        while self.0[r] != r {
            r = self.0[r];
        }
        let mut j = i;
        while self.0[j] != r {
            let next = self.0[j];
            self.0[j] = r;
            j = next;
        }
        r
    }
    /// Joins the sets of a and b; false where they were one already.
    fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.0[ra] = rb;
        true
    }
}

impl Network {
    /// Validates `spec` and builds the condensation. Errs, naming the element, the key and the
    /// value, for: no inertia, a duplicate or reserved name, an unknown node in `between` or
    /// `at`, an element between a node and itself, an inertia that no spring or clutch
    /// reaches, inertia ≤ 0, stiffness or damping < 0 (or both 0), capacity ≤ 0, a bad law,
    /// an order ≤ 0, clutches that close a loop, and a mean torque with no path to ground.
    pub fn new(mut spec: NetworkSpec) -> Result<Network, InvalidInput> {
        if spec.inertia.is_empty() {
            return Err(bad(
                "inertia".into(),
                "none",
                "at least one [[inertia]] with name and inertia",
            ));
        }
        // Names: unique across every element, never `ground`, not empty, no '.' or ',' (they
        // are CSV column prefixes and `--vary NAME.KEY` paths).
        let mut seen = std::collections::HashMap::new();
        let all_names = spec
            .inertia
            .iter()
            .map(|e| ("inertia", &e.name))
            .chain(spec.spring.iter().map(|e| ("spring", &e.name)))
            .chain(spec.clutch.iter().map(|e| ("clutch", &e.name)))
            .chain(spec.torque.iter().map(|e| ("torque", &e.name)));
        for (kind, name) in all_names {
            if name.is_empty() || name.contains(['.', ',', '"', ' ']) {
                return Err(bad(
                    format!("{kind}.name"),
                    format!("{name:?}"),
                    "a non-empty name without '.', ',', '\"' or spaces",
                ));
            }
            if name == GROUND {
                return Err(bad(
                    format!("{kind}.name"),
                    name,
                    "any name but `ground`, which is the fixed reference",
                ));
            }
            if let Some(first) = seen.insert(name.clone(), kind) {
                return Err(bad(
                    format!("{kind}.{name}.name"),
                    name,
                    &format!("a name used once (a {first} is already called {name:?})"),
                ));
            }
        }
        let inertia_names: Vec<String> = spec.inertia.iter().map(|e| e.name.clone()).collect();
        let index_of = |name: &str| inertia_names.iter().position(|n| n == name);
        let node = |kind: &str, elem: &str, name: &str| -> Result<Node, InvalidInput> {
            if name == GROUND {
                return Ok(Node::Ground);
            }
            index_of(name).map(Node::Inertia).ok_or_else(|| {
                bad(
                    format!("{kind}.{elem}.between"),
                    name,
                    &format!(
                        "the name of an [[inertia]] ({}) or `ground`",
                        inertia_names.join(", ")
                    ),
                )
            })
        };
        let ends =
            |kind: &str, elem: &str, between: &[String]| -> Result<[Node; 2], InvalidInput> {
                if between.len() != 2 {
                    return Err(bad(
                        format!("{kind}.{elem}.between"),
                        format!("{between:?}"),
                        "two node names [a, b]",
                    ));
                }
                let (a, b) = (
                    node(kind, elem, &between[0])?,
                    node(kind, elem, &between[1])?,
                );
                if a == b {
                    return Err(bad(
                        format!("{kind}.{elem}.between"),
                        format!("{between:?}"),
                        "two different nodes",
                    ));
                }
                Ok([a, b])
            };
        let mut inertias = Vec::new();
        for e in &spec.inertia {
            if !(e.inertia.is_finite() && e.inertia > 0.0) {
                return Err(bad(
                    format!("inertia.{}.inertia", e.name),
                    e.inertia,
                    "a finite number > 0",
                ));
            }
            inertias.push(e.inertia);
        }
        let mut springs = Vec::new();
        for e in &spec.spring {
            let ends = ends("spring", &e.name, &e.between)?;
            for (key, v) in [("stiffness", e.stiffness), ("damping", e.damping)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(bad(
                        format!("spring.{}.{key}", e.name),
                        v,
                        "a finite number >= 0",
                    ));
                }
            }
            if e.stiffness == 0.0 && e.damping == 0.0 {
                return Err(bad(
                    format!("spring.{}.stiffness", e.name),
                    0,
                    "stiffness > 0 or damping > 0 (an element with neither does nothing)",
                ));
            }
            springs.push(Spring {
                name: e.name.clone(),
                ends,
                stiffness: e.stiffness,
                damping: e.damping,
            });
        }
        let mut clutches = Vec::new();
        for e in spec.clutch.iter_mut() {
            let ends = ends("clutch", &e.name, &e.between)?;
            let field = |key: &str| format!("clutch.{}.{key}", e.name);
            if !(e.capacity.is_finite() && e.capacity > 0.0) {
                return Err(bad(field("capacity"), e.capacity, "a finite number > 0"));
            }
            let kind = match e.friction.as_deref() {
                None => FrictionKind::Tanh,
                Some(s) => FrictionKind::parse(s).map_err(|_| {
                    bad(
                        field("friction"),
                        s,
                        "one of tanh, decaying, coulomb, coulomb-decaying",
                    )
                })?,
            };
            let sigma = *e.sigma.get_or_insert(DEFAULT_SIGMA);
            if !(sigma.is_finite() && sigma > 0.0) {
                return Err(bad(field("sigma"), sigma, "a finite number > 0"));
            }
            let law = match kind {
                // The exact law has no σ (a σ given stays unused, so that a case switches
                // between the laws by its `friction` key alone).
                FrictionKind::Tanh | FrictionKind::Coulomb => {
                    for (key, v) in [("mu_k", e.mu_k), ("alpha", e.alpha)] {
                        if let Some(v) = v {
                            return Err(bad(
                                field(key),
                                v,
                                "no value: it belongs to friction = \"decaying\" or \"coulomb-decaying\"",
                            ));
                        }
                    }
                    ClutchLaw {
                        kind,
                        sigma,
                        mu_k: 1.0,
                        alpha: 0.0,
                    }
                }
                FrictionKind::Decaying | FrictionKind::CoulombDecaying => {
                    let mu_k = e.mu_k.unwrap_or(1.0);
                    let alpha = e.alpha.unwrap_or(0.0);
                    if !(mu_k.is_finite() && mu_k > 0.0 && mu_k <= 1.0) {
                        return Err(bad(field("mu_k"), mu_k, "a number in (0, 1]"));
                    }
                    if !(alpha.is_finite() && alpha >= 0.0) {
                        return Err(bad(field("alpha"), alpha, "a finite number >= 0"));
                    }
                    ClutchLaw {
                        kind,
                        sigma,
                        mu_k,
                        alpha,
                    }
                }
            };
            clutches.push(Clutch {
                name: e.name.clone(),
                ends,
                capacity: e.capacity,
                law,
            });
        }
        let mut torques = Vec::new();
        for e in &spec.torque {
            let at = match index_of(&e.at) {
                Some(i) => i,
                None => {
                    return Err(bad(
                        format!("torque.{}.at", e.name),
                        &e.at,
                        &format!("the name of an [[inertia]] ({})", inertia_names.join(", ")),
                    ))
                }
            };
            if !e.mean.is_finite() {
                return Err(bad(
                    format!("torque.{}.mean", e.name),
                    e.mean,
                    "a finite number",
                ));
            }
            let mut orders = Vec::new();
            for o in &e.orders {
                if o.order <= 0 {
                    return Err(bad(
                        format!("torque.{}.orders.order", e.name),
                        o.order,
                        "an integer >= 1 (and <= harmonics)",
                    ));
                }
                if !(o.amplitude.is_finite() && o.amplitude >= 0.0) {
                    return Err(bad(
                        format!("torque.{}.orders.amplitude", e.name),
                        o.amplitude,
                        "a finite number >= 0",
                    ));
                }
                if !o.phase.is_finite() {
                    return Err(bad(
                        format!("torque.{}.orders.phase", e.name),
                        o.phase,
                        "a finite number (radians)",
                    ));
                }
                orders.push((o.order as usize, o.amplitude, o.phase));
            }
            torques.push(Torque {
                name: e.name.clone(),
                at,
                mean: e.mean,
                orders,
            });
        }
        // Every inertia is reached by a spring or a clutch.
        for (i, name) in inertia_names.iter().enumerate() {
            let touches = |ends: &[Node; 2]| ends.contains(&Node::Inertia(i));
            if !springs.iter().any(|s| touches(&s.ends))
                && !clutches.iter().any(|c| touches(&c.ends))
            {
                return Err(bad(
                    format!("inertia.{name}"),
                    name,
                    "an inertia that a [[spring]] or a [[clutch]] connects to the network",
                ));
            }
        }
        // Clutches must not close a loop among themselves: B would lose rank (two interfaces
        // with one slip), and their torques would not be separable.
        let n = inertias.len();
        let node_id = |nd: Node| nd.index().unwrap_or(n);
        let mut loops = UnionFind((0..=n).collect());
        for c in &clutches {
            if !loops.union(node_id(c.ends[0]), node_id(c.ends[1])) {
                return Err(bad(
                    format!("clutch.{}.between", c.name),
                    format!("{:?}", spec.clutch.iter().find(|s| s.name == c.name).map(|s| &s.between)),
                    "ends that the other clutches do not already join (clutches in a closed loop have no separate slips: merge them into one clutch)",
                ));
            }
        }
        let mut network = Network {
            spec,
            inertia_names,
            inertias,
            springs,
            clutches,
            torques,
            reduced: Arc::new(Reduced::empty()),
        };
        network.reduced = Arc::new(network.reduce()?);
        Ok(network)
    }

    /// One line: "driveline: 3 inertias, clutch tcc (tanh, σ = 50), 2 springs, torque engine_torque".
    pub fn describe(&self) -> String {
        let clutches: Vec<String> = self
            .clutches
            .iter()
            .map(|c| {
                let law = match c.law.kind {
                    FrictionKind::Tanh => format!("tanh, σ = {}", c.law.sigma),
                    FrictionKind::Decaying => format!(
                        "decaying, σ = {}, μk = {}, α = {}",
                        c.law.sigma, c.law.mu_k, c.law.alpha
                    ),
                    FrictionKind::Coulomb => "exact Coulomb".to_string(),
                    FrictionKind::CoulombDecaying => {
                        format!("exact decaying, μk = {}, α = {}", c.law.mu_k, c.law.alpha)
                    }
                };
                format!("{} ({law})", c.name)
            })
            .collect();
        format!(
            "driveline: {} inertias, {} springs, clutches [{}]",
            self.n_inertias(),
            self.springs.len(),
            clutches.join(", ")
        )
    }

    /// The value at a `--vary` path `NAME.KEY` (see [`Network::with_value`]); errs naming the
    /// path and what it may be.
    pub fn value(&self, path: &str) -> Result<f64, InvalidInput> {
        let mut spec = self.spec.clone();
        Ok(*Self::slot(&mut spec, path)?)
    }

    /// The network with the scalar at `path` set to `v`, validated as a new network: `NAME.KEY`
    /// with NAME an element and KEY one of its keys (`inertia`; `stiffness`, `damping`;
    /// `capacity`, `sigma`, `mu_k`, `alpha`; `mean`, `amplitude.N`, `phase.N` for engine
    /// order N of a torque). Errs (field `vary`) for a path that does not exist or a key that
    /// does not belong to the element, and as [`Network::new`] for a value it refuses.
    pub fn with_value(&self, path: &str, v: f64) -> Result<Network, InvalidInput> {
        let mut spec = self.spec.clone();
        *Self::slot(&mut spec, path)? = v;
        Network::new(spec)
    }

    fn slot<'a>(spec: &'a mut NetworkSpec, path: &str) -> Result<&'a mut f64, InvalidInput> {
        let (name, key) = path.split_once('.').ok_or_else(|| {
            bad(
                "vary".into(),
                path,
                "NAME.KEY with NAME an element of the network",
            )
        })?;
        let names: Vec<String> = spec
            .inertia
            .iter()
            .map(|e| e.name.clone())
            .chain(spec.spring.iter().map(|e| e.name.clone()))
            .chain(spec.clutch.iter().map(|e| e.name.clone()))
            .chain(spec.torque.iter().map(|e| e.name.clone()))
            .collect();
        let wrong_key = |kind: &str, keys: &str| {
            bad(
                "vary".into(),
                path,
                &format!("a key of {kind} {name:?}: {keys}"),
            )
        };
        if let Some(e) = spec.inertia.iter_mut().find(|e| e.name == name) {
            return match key {
                "inertia" => Ok(&mut e.inertia),
                _ => Err(wrong_key("inertia", "inertia")),
            };
        }
        if let Some(e) = spec.spring.iter_mut().find(|e| e.name == name) {
            return match key {
                "stiffness" => Ok(&mut e.stiffness),
                "damping" => Ok(&mut e.damping),
                _ => Err(wrong_key("spring", "stiffness, damping")),
            };
        }
        if let Some(e) = spec.clutch.iter_mut().find(|e| e.name == name) {
            let decaying = e.friction.as_deref() == Some("decaying");
            return match key {
                "capacity" => Ok(&mut e.capacity),
                "sigma" => Ok(e.sigma.get_or_insert(DEFAULT_SIGMA)),
                "mu_k" | "mu-k" if decaying => Ok(e.mu_k.get_or_insert(1.0)),
                "alpha" if decaying => Ok(e.alpha.get_or_insert(0.0)),
                _ if decaying => Err(wrong_key("clutch", "capacity, sigma, mu_k, alpha")),
                _ => Err(wrong_key(
                    "clutch",
                    "capacity, sigma (mu_k and alpha with friction = \"decaying\")",
                )),
            };
        }
        if let Some(e) = spec.torque.iter_mut().find(|e| e.name == name) {
            let orders: Vec<String> = e.orders.iter().map(|o| o.order.to_string()).collect();
            let keys = format!(
                "mean, amplitude.N, phase.N for an order N it has ({})",
                orders.join(", ")
            );
            if key == "mean" {
                return Ok(&mut e.mean);
            }
            let (what, order) = key
                .split_once('.')
                .ok_or_else(|| wrong_key("torque", &keys))?;
            let order: i64 = order.parse().map_err(|_| wrong_key("torque", &keys))?;
            let o = e
                .orders
                .iter_mut()
                .find(|o| o.order == order)
                .ok_or_else(|| wrong_key("torque", &keys))?;
            return match what {
                "amplitude" => Ok(&mut o.amplitude),
                "phase" => Ok(&mut o.phase),
                _ => Err(wrong_key("torque", &keys)),
            };
        }
        Err(bad(
            "vary".into(),
            path,
            &format!(
                "NAME.KEY with NAME one of the elements: {}",
                names.join(", ")
            ),
        ))
    }

    /// N, the number of inertias.
    pub fn n_inertias(&self) -> usize {
        self.inertias.len()
    }

    /// nf, the number of clutches (the interfaces of the harmonic balance).
    pub fn n_interfaces(&self) -> usize {
        self.clutches.len()
    }

    /// The highest engine order of any torque (0 with none).
    pub fn max_order(&self) -> usize {
        self.torques
            .iter()
            .flat_map(|t| t.orders.iter().map(|o| o.0))
            .max()
            .unwrap_or(0)
    }

    /// Errs (naming the torque) where an order exceeds nh: that harmonic is not in the balance.
    pub fn check_orders(&self, harmonics: usize) -> Result<(), InvalidInput> {
        for t in &self.torques {
            for &(order, _, _) in &t.orders {
                if order > harmonics {
                    return Err(bad(
                        format!("torque.{}.orders.order", t.name),
                        order,
                        &format!("an integer in 1..=harmonics = {harmonics}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// T_n, the complex excitation vector of harmonic n ≥ 1 (N entries, s + ic per inertia).
    pub(crate) fn torque_harmonic(&self, n: usize) -> Vec<Complex64> {
        let mut t = vec![Complex64::new(0.0, 0.0); self.n_inertias()];
        for tq in &self.torques {
            for &(order, amp, phase) in &tq.orders {
                if order == n {
                    // amp·sin(nθ + φ) = amp·cos φ·sin nθ + amp·sin φ·cos nθ.
                    t[tq.at] += Complex64::new(amp * phase.cos(), amp * phase.sin());
                }
            }
        }
        t
    }

    /// The mean torque on each inertia.
    fn torque_mean(&self) -> DVector<f64> {
        let mut t = DVector::zeros(self.n_inertias());
        for tq in &self.torques {
            t[tq.at] += tq.mean;
        }
        t
    }

    /// T(t) on inertia i at time t (fundamental ω): for the time integration.
    pub fn torque_at(&self, omega: f64, t: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|x| *x = 0.0);
        for tq in &self.torques {
            let mut v = tq.mean;
            for &(order, amp, phase) in &tq.orders {
                v += amp * (order as f64 * omega * t + phase).sin();
            }
            out[tq.at] += v;
        }
    }

    /// A basis of null(Bᵀ), the motions with every clutch stuck: one indicator column per
    /// group of inertias that the clutches join (groups joined to ground drop out). Unlike an
    /// orthonormal basis it keeps the stuck network's stiffness as sparse as the network (a
    /// chain stays a chain), ordered by each group's first inertia.
    fn merge_basis(&self) -> DMatrix<f64> {
        let n = self.n_inertias();
        let mut uf = UnionFind((0..=n).collect());
        for c in &self.clutches {
            let id = |nd: Node| nd.index().unwrap_or(n);
            uf.union(id(c.ends[0]), id(c.ends[1]));
        }
        let ground = uf.find(n);
        let mut roots: Vec<usize> = Vec::new();
        let mut of = vec![usize::MAX; n];
        for (i, slot) in of.iter_mut().enumerate() {
            let r = uf.find(i);
            if r == ground {
                continue;
            }
            *slot = match roots.iter().position(|&x| x == r) {
                Some(p) => p,
                None => {
                    roots.push(r);
                    roots.len() - 1
                }
            };
        }
        let mut phi = DMatrix::zeros(n, roots.len());
        for (i, &g) in of.iter().enumerate() {
            if g != usize::MAX {
                phi[(i, g)] = 1.0;
            }
        }
        phi
    }

    fn reduce(&self) -> Result<Reduced, InvalidInput> {
        let n = self.n_inertias();
        let nf = self.n_interfaces();
        let mut k = DMatrix::zeros(n, n);
        let mut c = DMatrix::zeros(n, n);
        let stamp = |m: &mut DMatrix<f64>, ends: &[Node; 2], v: f64| {
            let (a, b) = (ends[0].index(), ends[1].index());
            if let Some(a) = a {
                m[(a, a)] += v;
            }
            if let Some(b) = b {
                m[(b, b)] += v;
            }
            if let (Some(a), Some(b)) = (a, b) {
                m[(a, b)] -= v;
                m[(b, a)] -= v;
            }
        };
        for s in &self.springs {
            stamp(&mut k, &s.ends, s.stiffness);
            stamp(&mut c, &s.ends, s.damping);
        }
        let mass = DMatrix::from_diagonal(&DVector::from_vec(self.inertias.clone()));
        let mut b = DMatrix::zeros(n, nf);
        for (j, cl) in self.clutches.iter().enumerate() {
            if let Some(a) = cl.ends[0].index() {
                b[(a, j)] = 1.0;
            }
            if let Some(bb) = cl.ends[1].index() {
                b[(bb, j)] = -1.0;
            }
        }
        // Ψ = B(BᵀB)⁻¹ (BᵀB is invertible: no clutch loop), Φ the merge basis of null(Bᵀ).
        let btb = b.transpose() * &b;
        let psi = if nf > 0 {
            &b * btb
                .clone()
                .try_inverse()
                .expect("no clutch loop: BᵀB is invertible")
        } else {
            DMatrix::zeros(n, 0)
        };
        let phi = band_order(self.merge_basis(), &k, &c, &mass);
        let project = |p: &DMatrix<f64>, q: &DMatrix<f64>| {
            [
                p.transpose() * &k * q,
                p.transpose() * &c * q,
                p.transpose() * &mass * q,
            ]
        };
        let proj = [
            project(&phi, &phi),
            project(&phi, &psi),
            project(&psi, &phi),
            project(&psi, &psi),
        ];
        let excite = |basis: &DMatrix<f64>| -> Vec<Vec<(f64, f64)>> {
            (1..=self.max_order())
                .map(|n| {
                    let t = self.torque_harmonic(n);
                    (0..basis.ncols())
                        .map(|c| {
                            (0..n_rows(basis)).fold((0.0, 0.0), |(re, im), r| {
                                (re + basis[(r, c)] * t[r].re, im + basis[(r, c)] * t[r].im)
                            })
                        })
                        .collect()
                })
                .collect()
        };
        let (t_phi, t_psi) = (excite(&phi), excite(&psi));

        let band = {
            let [kk, cc, mm] = &proj[PROJ_PHI_PHI];
            let identity: Vec<usize> = (0..kk.nrows()).collect();
            bandwidths(kk.nrows(), &identity, |i, j| {
                kk[(i, j)] != 0.0 || cc[(i, j)] != 0.0 || mm[(i, j)] != 0.0
            })
        };
        let packed = Packed::new(&proj, band);

        // Stiffness components (springs with k > 0), ground as node n.
        let mut uf = UnionFind((0..=n).collect());
        for s in &self.springs {
            if s.stiffness > 0.0 {
                let id = |nd: Node| nd.index().unwrap_or(n);
                uf.union(id(s.ends[0]), id(s.ends[1]));
            }
        }
        let ground_root = uf.find(n);
        let mut roots: Vec<usize> = Vec::new();
        let mut component = vec![0; n];
        let mut grounded = vec![false; n];
        for (i, comp) in component.iter_mut().enumerate() {
            let r = uf.find(i);
            if r == ground_root {
                *comp = usize::MAX;
                grounded[i] = true;
            } else {
                *comp = match roots.iter().position(|&x| x == r) {
                    Some(p) => p,
                    None => {
                        roots.push(r);
                        roots.len() - 1
                    }
                };
            }
        }
        let r = roots.len();
        let mut n0 = DMatrix::zeros(n, r);
        for i in 0..n {
            if component[i] != usize::MAX {
                n0[(i, component[i])] = 1.0;
            }
        }
        let t0 = self.torque_mean();
        let cw = n0.transpose() * &c * &n0;
        let g = b.transpose() * &n0;
        let t0w_full = n0.transpose() * &t0;
        // Floating modes that neither a damper nor a clutch reaches: null([Cw; G]).
        let mut stacked = DMatrix::zeros(r + nf, r);
        stacked.view_mut((0, 0), (r, r)).copy_from(&cw);
        stacked.view_mut((r, 0), (nf, r)).copy_from(&g);
        let (free, fixed) = split_null_space(&stacked);
        let scale = t0.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for v in free.column_iter() {
            let net = v.dot(&t0w_full);
            if net.abs() > 1e-9 * scale {
                let members: Vec<&str> = (0..n)
                    .filter(|&i| component[i] != usize::MAX && v[component[i]].abs() > 1e-9)
                    .map(|i| self.inertia_names[i].as_str())
                    .collect();
                let acting: Vec<&str> = self
                    .torques
                    .iter()
                    .filter(|t| {
                        t.mean != 0.0 && members.contains(&self.inertia_names[t.at].as_str())
                    })
                    .map(|t| t.name.as_str())
                    .collect();
                return Err(bad(
                    format!("torque.{}.mean", acting.first().copied().unwrap_or("?")),
                    format!(
                        "{} on inertias [{}]",
                        acting.join(", "),
                        members.join(", ")
                    ),
                    "a mean torque on inertias that a spring, a damper or a clutch ties to ground: \
                     these inertias have no path to ground, so a net mean torque accelerates them \
                     without bound and there is no periodic steady state",
                ));
            }
        }
        // Restrict the mean speeds to the modes that the dampers and clutches determine.
        let n0r = &n0 * &fixed;
        let rr = fixed.ncols();
        let cwr = fixed.transpose() * &cw * &fixed;
        let gr = &g * &fixed;
        let t0w = fixed.transpose() * &t0w_full;
        let mut sr = DMatrix::zeros(rr + nf, rr);
        sr.view_mut((0, 0), (rr, rr)).copy_from(&cwr);
        sr.view_mut((rr, 0), (nf, rr)).copy_from(&gr);
        let mut y = left_null_space(&sr, nf);
        // Clear the eigensolver's round-off (~1e-16; y is orthonormal, so its entries are
        // O(1)): where the mean balance leaves a clutch's mean slip free, A0's row must be
        // exactly 0. A residue of 1e-17 there makes u0 = (F0 − T0)/1e-17 ≈ 1e16, with the
        // clutch saturated, a spurious root of the balance that Newton does converge to
        // (‖R‖ ~ 1e-17: every clutch torque at ±T_sf and the residue cancelled by A0·u0).
        y.apply(|x| {
            if x.abs() < 1e-12 {
                *x = 0.0;
            }
        });
        let y1 = y.rows(0, rr).into_owned();
        let y2 = y.rows(rr, nf).into_owned();
        let a0 = y2.transpose();
        let m0 = -(y1.transpose() * gr.transpose());
        let q0 = -(y1.transpose() * &t0w);
        let s_pinv = if rr > 0 {
            (sr.transpose() * &sr)
                .try_inverse()
                .map(|inv| inv * sr.transpose())
                .unwrap_or_else(|| DMatrix::zeros(rr, rr + nf))
        } else {
            DMatrix::zeros(0, nf)
        };
        let k_pinv = k
            .clone()
            .pseudo_inverse(1e-12 * k.amax().max(1e-300))
            .unwrap_or_else(|_| DMatrix::zeros(n, n));
        Ok(Reduced {
            n,
            nf,
            k,
            c,
            b,
            psi,
            phi,
            proj,
            t_phi,
            t_psi,
            packed,
            band,
            a0,
            m0,
            q0,
            n0: n0r,
            s_pinv,
            g_red: gr,
            t0w,
            t0,
            k_pinv,
            component,
            grounded,
        })
    }

    /// The slip θa' − θb' of clutch j from the inertias' speeds.
    pub fn slip_of(&self, j: usize, speed: &[f64]) -> f64 {
        let e = self.clutches[j].ends;
        let s = |nd: Node| nd.index().map_or(0.0, |i| speed[i]);
        s(e[0]) - s(e[1])
    }

    /// The twist θa − θb of spring s from the angles.
    pub fn twist_of(&self, s: usize, theta: &[f64]) -> f64 {
        let e = self.springs[s].ends;
        let a = |nd: Node| nd.index().map_or(0.0, |i| theta[i]);
        a(e[0]) - a(e[1])
    }
}

impl Reduced {
    fn empty() -> Reduced {
        let z = || DMatrix::zeros(0, 0);
        Reduced {
            n: 0,
            nf: 0,
            k: z(),
            c: z(),
            b: z(),
            psi: z(),
            phi: z(),
            proj: [
                [z(), z(), z()],
                [z(), z(), z()],
                [z(), z(), z()],
                [z(), z(), z()],
            ],
            t_phi: Vec::new(),
            t_psi: Vec::new(),
            packed: Packed::default(),
            band: (0, 0),
            a0: z(),
            m0: z(),
            q0: DVector::zeros(0),
            n0: z(),
            s_pinv: z(),
            g_red: z(),
            t0w: DVector::zeros(0),
            t0: DVector::zeros(0),
            k_pinv: z(),
            component: Vec::new(),
            grounded: Vec::new(),
        }
    }
}

/// The merge basis `phi` with its columns reordered to a narrower band of ΦᵀZΦ where reverse
/// Cuthill–McKee finds one: the per-harmonic band elimination costs about m·lo·(lo + hi + 1)
/// complex operations, so the order of the smaller cost is kept (the file order on a tie: a
/// chain written in order is already tridiagonal). The condensation is the same in any order
/// (Φ's columns only renumber the stuck network's coordinates), so this changes round-off only.
fn band_order(
    phi: DMatrix<f64>,
    k: &DMatrix<f64>,
    c: &DMatrix<f64>,
    mass: &DMatrix<f64>,
) -> DMatrix<f64> {
    let m = phi.ncols();
    if m < 3 {
        return phi;
    }
    let [kk, cc, mm] = [k, c, mass].map(|x| phi.transpose() * x * &phi);
    let nonzero = |i: usize, j: usize| kk[(i, j)] != 0.0 || cc[(i, j)] != 0.0 || mm[(i, j)] != 0.0;
    let adjacent: Vec<Vec<usize>> = (0..m)
        .map(|i| (0..m).filter(|&j| j != i && nonzero(i, j)).collect())
        .collect();
    let cost = |(lo, hi): (usize, usize)| lo * (lo + hi + 1);
    let identity: Vec<usize> = (0..m).collect();
    let rcm = reverse_cuthill_mckee(&adjacent);
    if cost(bandwidths(m, &rcm, nonzero)) < cost(bandwidths(m, &identity, nonzero)) {
        DMatrix::from_fn(phi.nrows(), m, |i, j| phi[(i, rcm[j])])
    } else {
        phi
    }
}

/// The lower and upper bandwidths of an n×n pattern (`nonzero(i, j)`) in the order `order`
/// (position → original index).
pub(crate) fn bandwidths(
    n: usize,
    order: &[usize],
    nonzero: impl Fn(usize, usize) -> bool,
) -> (usize, usize) {
    let (mut lo, mut hi) = (0, 0);
    for i in 0..n {
        for j in 0..n {
            if nonzero(order[i], order[j]) {
                if i > j {
                    lo = lo.max(i - j);
                } else {
                    hi = hi.max(j - i);
                }
            }
        }
    }
    (lo, hi)
}

/// The reverse Cuthill–McKee order of a symmetric pattern given by its adjacency lists
/// (`adjacent[i]`: the j ≠ i with a nonzero (i, j)): position → original index. Each
/// connected part starts from a node of least degree (ties to the lowest index) and is
/// numbered breadth first, neighbours by increasing degree; the whole order is then reversed.
/// A chain or a tree comes out with a bandwidth near its smallest; the order is deterministic.
pub(crate) fn reverse_cuthill_mckee(adjacent: &[Vec<usize>]) -> Vec<usize> {
    let n = adjacent.len();
    let degree: Vec<usize> = adjacent.iter().map(|a| a.len()).collect();
    let mut placed = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let start = (0..n)
            .filter(|&i| !placed[i])
            .min_by_key(|&i| (degree[i], i))
            .expect("a node is left");
        placed[start] = true;
        let mut head = order.len();
        order.push(start);
        while head < order.len() {
            let node = order[head];
            head += 1;
            let mut next: Vec<usize> = adjacent[node]
                .iter()
                .copied()
                .filter(|&j| !placed[j])
                .collect();
            next.sort_by_key(|&j| (degree[j], j));
            next.dedup();
            for j in next {
                placed[j] = true;
                order.push(j);
            }
        }
    }
    order.reverse();
    order
}

fn n_rows(m: &DMatrix<f64>) -> usize {
    m.nrows()
}

/// The orthonormal eigenvectors of a symmetric projector with eigenvalue > `threshold`.
fn eigenvectors_above(m: &DMatrix<f64>, threshold: f64) -> DMatrix<f64> {
    let n = m.nrows();
    let sym = (m + m.transpose()) * 0.5;
    let eig = sym.symmetric_eigen();
    let cols: Vec<DVector<f64>> = (0..n)
        .filter(|&i| eig.eigenvalues[i] > threshold)
        .map(|i| eig.eigenvectors.column(i).into_owned())
        .collect();
    if cols.is_empty() {
        DMatrix::zeros(n, 0)
    } else {
        DMatrix::from_columns(&cols)
    }
}

/// Splits R^r (the columns of `s`, (rows × r)) into null(s) and its orthogonal complement,
/// both orthonormal bases (r × d0, r × (r − d0)).
fn split_null_space(s: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let r = s.ncols();
    if r == 0 {
        return (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0));
    }
    let sts = s.transpose() * s;
    let eig = sts.clone().symmetric_eigen();
    let top = eig.eigenvalues.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let tol = 1e-12 * top.max(1e-300);
    let pick = |null: bool| -> DMatrix<f64> {
        let cols: Vec<DVector<f64>> = (0..r)
            .filter(|&i| (eig.eigenvalues[i].abs() <= tol) == null)
            .map(|i| eig.eigenvectors.column(i).into_owned())
            .collect();
        if cols.is_empty() {
            DMatrix::zeros(r, 0)
        } else {
            DMatrix::from_columns(&cols)
        }
    };
    if top == 0.0 {
        return (DMatrix::identity(r, r), DMatrix::zeros(r, 0));
    }
    (pick(true), pick(false))
}

/// An orthonormal basis (rows × k) of the left null space of `s` (full column rank).
fn left_null_space(s: &DMatrix<f64>, k: usize) -> DMatrix<f64> {
    let rows = s.nrows();
    if s.ncols() == 0 {
        return DMatrix::identity(rows, rows);
    }
    let sts = s.transpose() * s;
    let proj = s * sts.try_inverse().expect("full column rank after the split") * s.transpose();
    let y = eigenvectors_above(&(DMatrix::identity(rows, rows) - proj), 0.5);
    debug_assert_eq!(y.ncols(), k);
    y
}

/// A shared network in [`crate::params::Params`]: cloning is a reference count, and it
/// serialises as its specification (and deserialises by validating that again).
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkRef(pub Arc<Network>);

impl std::ops::Deref for NetworkRef {
    type Target = Network;
    fn deref(&self) -> &Network {
        &self.0
    }
}

impl Serialize for NetworkRef {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.spec.serialize(s)
    }
}

impl<'de> Deserialize<'de> for NetworkRef {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let spec = NetworkSpec::deserialize(d)?;
        Network::new(spec)
            .map(|n| NetworkRef(Arc::new(n)))
            .map_err(|e| serde::de::Error::custom(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn spec(text: &str) -> NetworkSpec {
        toml::from_str(text).expect("a network")
    }

    fn paper(i1: f64, zeta: f64, tm: f64, tp: f64) -> Network {
        Network::new(spec(&format!(
            r#"
            inertia = [{{ name = "i1", inertia = {i1} }}, {{ name = "i2", inertia = 1.0 }}]
            spring = [{{ name = "k", between = ["i2", "ground"], stiffness = 1.0, damping = {} }}]
            clutch = [{{ name = "c", between = ["i1", "i2"], capacity = 1.0 }}]
            torque = [{{ name = "t", at = "i1", mean = {tm}, orders = [{{ order = 1, amplitude = {tp} }}] }}]
            "#,
            2.0 * zeta
        )))
        .unwrap()
    }

    /// The paper's system as a network has eq. (26) divided by its M: A = I1ΩD/M, Q = T/M, and
    /// at n = 0 the balance ±(F0 − T_m).
    #[test]
    fn the_paper_system_condenses_to_eq_26() {
        let (i1, zeta, tm, tp) = (10.0, 0.02, 0.5, 1.5);
        let net = paper(i1, zeta, tm, tp);
        let nh = 4;
        let omega = 0.37;
        let (mut a, mut m, mut p) = (
            vec![Complex64::default(); nh + 1],
            vec![Complex64::default(); nh + 1],
            vec![Complex64::default(); nh + 1],
        );
        let mut q = vec![0.0; 2 * nh + 1];
        net.fill_operators(omega, nh, &mut a, &mut m, &mut p, &mut q);
        // n = 0: A0 = 0, and M0·F0 = Q0 is F0 = T_m up to the sign.
        assert!(a[0].norm() < 1e-14);
        assert!((q[0] / m[0].re - tm).abs() < 1e-14, "{:?} {:?}", m[0], q[0]);
        for n in 1..=nh {
            let w = n as f64 * omega;
            let h = Complex64::new(1.0 - w * w, 2.0 * zeta * w);
            let mp = 1.0 - i1 * w * w / h;
            let ap = Complex64::new(0.0, i1 * w) / mp;
            // Round-off of a 1×1 Schur complement: 1e-12 relative.
            assert!(
                (a[n] - ap).norm() < 1e-12 * ap.norm(),
                "n {n}: {} vs {ap}",
                a[n]
            );
            let qp = if n == 1 {
                Complex64::new(tp, 0.0) / mp
            } else {
                Complex64::default()
            };
            let qn = Complex64::new(q[2 * n - 1], q[2 * n]);
            assert!(
                (qn - qp).norm() < 1e-12 * (1.0 + qp.norm()),
                "n {n}: {qn} vs {qp}"
            );
        }
    }

    /// The engine of a vehicle on road load is tied to the rest by the clutch alone, so the
    /// mean balance fixes the clutch's mean torque (F0 = T_m) and leaves its mean slip free:
    /// A0 must be exactly 0. It was 7.8e-17 (the eigensolver's round-off), and Newton from
    /// zeros at Ω = 0.5 converged (‖R‖ = 6e-17) to u0 = 9e15 with the clutch saturated,
    /// A0·u0 = 0.7 cancelling F0 − T_m = 1 − 0.3.
    #[test]
    fn a_free_mean_slip_has_no_round_off_in_the_mean_balance() {
        let net = Network::new(spec(
            r#"
            inertia = [{ name = "engine", inertia = 1.0 }, { name = "hub", inertia = 0.2 },
                       { name = "gearbox", inertia = 1.0 }, { name = "wheel", inertia = 2.0 },
                       { name = "vehicle", inertia = 30.0 }]
            spring = [{ name = "damper", between = ["hub", "gearbox"], stiffness = 4.0, damping = 0.04 },
                      { name = "shaft", between = ["gearbox", "wheel"], stiffness = 8.0, damping = 0.08 },
                      { name = "tyre", between = ["wheel", "vehicle"], stiffness = 3.0, damping = 0.2 },
                      { name = "road", between = ["vehicle", "ground"], damping = 1.5 }]
            clutch = [{ name = "clutch", between = ["engine", "hub"], capacity = 1.0, sigma = 30.0 }]
            torque = [{ name = "t", at = "engine", mean = 0.3, orders = [{ order = 1, amplitude = 12.0 }] }]
            "#,
        ))
        .unwrap();
        let nh = 2;
        let zero = Complex64::new(0.0, 0.0);
        let (mut a, mut m, mut p) = (vec![zero; nh + 1], vec![zero; nh + 1], vec![zero; nh + 1]);
        let mut q = vec![0.0; 2 * nh + 1];
        net.fill_operators(0.5, nh, &mut a, &mut m, &mut p, &mut q);
        assert_eq!(a[0], zero);
        // M0·F0 = Q0 is F0 = T_m up to the sign.
        assert!((q[0] / m[0].re - 0.3).abs() < 1e-15, "{:?} {}", m[0], q[0]);
    }

    #[test]
    fn a_mean_torque_with_no_path_to_ground_is_refused() {
        let e = Network::new(spec(
            r#"
            inertia = [{ name = "a", inertia = 1.0 }, { name = "b", inertia = 1.0 }]
            spring = [{ name = "s", between = ["a", "b"], stiffness = 1.0 }]
            torque = [{ name = "t", at = "a", mean = 0.5 }]
            "#,
        ))
        .unwrap_err();
        assert_eq!(e.field, "torque.t.mean");
        assert!(e.value.contains("a, b"), "{e:?}");
        // The same with zero mean is a free-free chain: accepted (its drift is taken as 0).
        assert!(Network::new(spec(
            r#"
            inertia = [{ name = "a", inertia = 1.0 }, { name = "b", inertia = 1.0 }]
            spring = [{ name = "s", between = ["a", "b"], stiffness = 1.0 }]
            torque = [{ name = "t", at = "a", orders = [{ order = 1, amplitude = 1.0 }] }]
            "#,
        ))
        .is_ok());
    }

    #[test]
    fn bad_elements_are_refused_by_name() {
        let base = |extra: &str| {
            format!(
                r#"
                inertia = [{{ name = "a", inertia = 1.0 }}, {{ name = "b", inertia = 2.0 }}]
                {extra}
                "#
            )
        };
        for (extra, field) in [
            (
                r#"spring = [{ name = "s", between = ["a", "x"], stiffness = 1.0 }]"#,
                "spring.s.between",
            ),
            (
                r#"spring = [{ name = "s", between = ["a", "a"], stiffness = 1.0 }]"#,
                "spring.s.between",
            ),
            (
                r#"spring = [{ name = "a", between = ["a", "b"], stiffness = 1.0 }]"#,
                "spring.a.name",
            ),
            (
                r#"spring = [{ name = "s", between = ["a", "b"], stiffness = -1.0 }]"#,
                "spring.s.stiffness",
            ),
            (
                r#"spring = [{ name = "s", between = ["a", "b"], damping = -1.0, stiffness = 1.0 }]"#,
                "spring.s.damping",
            ),
            (
                r#"spring = [{ name = "s", between = ["a", "ground"], stiffness = 1.0 }]"#,
                "inertia.b",
            ),
            (
                r#"clutch = [{ name = "c", between = ["a", "b"], capacity = 0.0 }]
               spring = [{ name = "s", between = ["a", "ground"], stiffness = 1.0 }]"#,
                "clutch.c.capacity",
            ),
            (
                r#"clutch = [{ name = "c", between = ["a", "b"], capacity = 1.0 }, { name = "d", between = ["b", "a"], capacity = 1.0 }]"#,
                "clutch.d.between",
            ),
        ] {
            let e = Network::new(spec(&base(extra))).unwrap_err();
            assert_eq!(e.field, field, "{extra}: {e:?}");
        }
        let e = Network::new(spec(&base(
            r#"spring = [{ name = "s", between = ["a", "b"], stiffness = 1.0 }, { name = "g", between = ["b", "ground"], stiffness = 1.0 }]
               torque = [{ name = "t", at = "a", orders = [{ order = 0, amplitude = 1.0 }] }]"#,
        )))
        .unwrap_err();
        assert_eq!(e.field, "torque.t.orders.order");
        let inertia = Network::new(spec(
            r#"inertia = [{ name = "a", inertia = 0.0 }]
               spring = [{ name = "s", between = ["a", "ground"], stiffness = 1.0 }]"#,
        ))
        .unwrap_err();
        assert_eq!(inertia.field, "inertia.a.inertia");
    }

    #[test]
    fn reverse_cuthill_mckee_narrows_a_scrambled_chain() {
        // A chain 0-1-...-9 numbered out of order has a wide band; RCM finds a chain's
        // order again (bandwidth 1), and a star's (every leaf next to the hub) stays at n − 1
        // at worst on one side.
        let scramble = [3, 7, 0, 9, 5, 1, 8, 2, 6, 4];
        let n = scramble.len();
        let mut adjacent = vec![Vec::new(); n];
        for w in scramble.windows(2) {
            adjacent[w[0]].push(w[1]);
            adjacent[w[1]].push(w[0]);
        }
        let nonzero = |i: usize, j: usize| i == j || adjacent[i].contains(&j);
        let identity: Vec<usize> = (0..n).collect();
        assert!(bandwidths(n, &identity, nonzero).0 > 1);
        let order = reverse_cuthill_mckee(&adjacent);
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, identity, "a permutation");
        assert_eq!(bandwidths(n, &order, nonzero), (1, 1));
    }
}
