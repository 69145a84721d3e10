//! `ξ`-polynomials whose shifted-Chebyshev coefficients are nodes ([`NodePoly`]): the
//! scaled form of trial functions, products, integrals, sums, and evaluation at the
//! station.

use rustc_hash::FxHashMap as HashMap;

use num_traits::{Signed, Zero};

use super::{NodeMatrix, NodePoly, Station};
use crate::program::{NodeId, Program};
use crate::rational::{Rational, int, ratio};
use crate::series::CoordinateSpec;
use crate::xipoly::XiPoly;

/// `T_k(2ξ − 1)` as nodes, by `T_{k+1} = 2x T_k − T_{k−1}`, extended on demand.
struct ChebyshevValues {
    x: NodeId,
    values: Vec<NodeId>,
}

impl ChebyshevValues {
    fn new(p: &mut Program) -> ChebyshevValues {
        let xi = p.xi();
        let two_xi = p.scale(&int(2), xi);
        let one = p.constant(int(1));
        let x = p.sub(two_xi, one);
        ChebyshevValues {
            x,
            values: vec![one, x],
        }
    }

    fn get(&mut self, p: &mut Program, k: usize) -> NodeId {
        while self.values.len() <= k {
            let n = self.values.len();
            let two_x = p.scale(&int(2), self.x);
            let a = p.mul(two_x, self.values[n - 1]);
            let t = p.sub(a, self.values[n - 2]);
            self.values.push(t);
        }
        self.values[k]
    }
}

/// Evaluates coefficient arrays at the station: `Σ_k c_k T_k` (at the tip `Σ_k c_k`).
pub(super) struct Evaluator {
    station: Station,
    chebyshev: Option<ChebyshevValues>,
    powers: Vec<NodeId>,
    exact_cache: HashMap<XiPoly, NodeId>,
}

impl Evaluator {
    pub(super) fn new(p: &mut Program, station: Station) -> Evaluator {
        let chebyshev = (station == Station::General).then(|| ChebyshevValues::new(p));
        Evaluator {
            station,
            chebyshev,
            powers: Vec::new(),
            exact_cache: HashMap::default(),
        }
    }

    /// Value of node-coefficient array `c` at the station.
    pub(super) fn nodes(&mut self, p: &mut Program, c: &[NodeId]) -> NodeId {
        let mut terms = Vec::with_capacity(c.len());
        for (k, &ck) in c.iter().enumerate() {
            if p.is_zero(ck) {
                continue;
            }
            let term = match (&mut self.chebyshev, self.station) {
                (Some(t), Station::General) => {
                    let tk = t.get(p, k);
                    p.mul(ck, tk)
                }
                _ => ck,
            };
            terms.push(term);
        }
        p.sum(&terms)
    }

    /// Value of the exact polynomial `c(ξ)` at the station, as a node.
    pub(super) fn exact(&mut self, p: &mut Program, c: &XiPoly) -> NodeId {
        if let Some(&id) = self.exact_cache.get(c) {
            return id;
        }
        let id = self.exact_uncached(p, c);
        self.exact_cache.insert(c.clone(), id);
        id
    }

    fn exact_uncached(&mut self, p: &mut Program, c: &XiPoly) -> NodeId {
        match self.station {
            Station::Tip => p.constant(c.at_tip()),
            Station::General => {
                // The form with the smaller rounding bound on [0, 1]: power form when
                // Σ|a_k| ≤ Σ|b_k| (no cancellation to fear, e.g. ξ^j/j!), else Chebyshev.
                let b = c.to_chebyshev();
                let magnitude = |v: &[Rational]| v.iter().map(|x| x.abs()).sum::<Rational>();
                if magnitude(c.coeffs()) <= magnitude(&b) {
                    let mut terms = Vec::new();
                    for (k, a) in c.coeffs().iter().enumerate() {
                        if a.is_zero() {
                            continue;
                        }
                        let power = self.power(p, k);
                        terms.push(p.scale(a, power));
                    }
                    p.sum(&terms)
                } else {
                    let nodes: Vec<NodeId> = b.into_iter().map(|a| p.constant(a)).collect();
                    self.nodes(p, &nodes)
                }
            }
        }
    }

    /// `ξ^k` as a node, `ξ^k = ξ^(k−1) · ξ` (shared).
    fn power(&mut self, p: &mut Program, k: usize) -> NodeId {
        if self.powers.is_empty() {
            let one = p.constant(int(1));
            self.powers.push(one);
        }
        while self.powers.len() <= k {
            let xi = p.xi();
            let last = *self.powers.last().expect("ξ^0 is present");
            let next = p.mul(last, xi);
            self.powers.push(next);
        }
        self.powers[k]
    }
}

/// Trial functions in the scaled shifted-Chebyshev form used by `add_product`:
/// `a'_0 = a_0`, `a'_k = a_k / 2`, so that a product needs one multiplication per pair.
pub(super) fn scaled_trials(coordinates: &[CoordinateSpec]) -> Vec<Vec<Rational>> {
    coordinates
        .iter()
        .map(|c| {
            c.trial
                .to_chebyshev()
                .into_iter()
                .enumerate()
                .map(|(k, a)| if k == 0 { a } else { a * ratio(1, 2) })
                .collect()
        })
        .collect()
}

/// `Ψ = ∫_0^ξ ψ` of a coordinate's trial function, in the scaled shifted-Chebyshev form
/// of `add_product`.
pub(super) fn scaled_integral(p: &mut Program, coordinate: &CoordinateSpec) -> NodePoly {
    coordinate
        .trial
        .integral()
        .to_chebyshev()
        .into_iter()
        .enumerate()
        .map(|(k, a)| p.constant(if k == 0 { a } else { a * ratio(1, 2) }))
        .collect()
}

/// `Ψ ẽ_f M`: rows `f+1` and `f+2` of `ẽ_f M` are `−M_(f+2)` and `M_(f+1)`, row `f` zero.
pub(super) fn times_axis(p: &mut Program, m: &NodeMatrix, f: usize, psi: &[NodeId]) -> NodeMatrix {
    let (g, h) = ((f + 1) % 3, (f + 2) % 3);
    let mut out: NodeMatrix = Default::default();
    for b in 0..3 {
        add_product(p, &mut out[g][b], &m[h][b], psi, true);
        add_product(p, &mut out[h][b], &m[g][b], psi, false);
    }
    out
}

/// The 12 coefficient arrays of a pose, rotation row-major first, trailing zeros dropped.
pub(super) fn flatten(
    p: &Program,
    rotation: &[[NodePoly; 3]; 3],
    displacement: &[NodePoly; 3],
) -> [NodePoly; 12] {
    std::array::from_fn(|k| {
        let mut poly = if k < 9 {
            rotation[k / 3][k % 3].clone()
        } else {
            displacement[k - 9].clone()
        };
        while poly.last().is_some_and(|&id| p.is_zero(id)) {
            poly.pop();
        }
        poly
    })
}

/// `acc ± a · k'`, where `k'` is in the scaled form (`k'_0 = k_0`, `k'_j = k_j/2`):
/// `T_i T_0 = T_i` and `T_i T_j = (T_{i+j} + T_{|i−j|})/2`.
pub(super) fn add_product(
    p: &mut Program,
    acc: &mut NodePoly,
    a: &[NodeId],
    k: &[NodeId],
    negative: bool,
) {
    if a.iter().all(|&x| p.is_zero(x)) || k.iter().all(|&x| p.is_zero(x)) {
        return;
    }
    let len = a.len() + k.len() - 1;
    if acc.len() < len {
        acc.resize(len, p.zero());
    }
    let accumulate = |p: &mut Program, acc: &mut NodePoly, index: usize, term: NodeId| {
        acc[index] = if negative {
            p.sub(acc[index], term)
        } else {
            p.add(acc[index], term)
        };
    };
    for (i, &ai) in a.iter().enumerate() {
        if p.is_zero(ai) {
            continue;
        }
        for (j, &kj) in k.iter().enumerate() {
            if p.is_zero(kj) {
                continue;
            }
            let term = p.mul(ai, kj);
            accumulate(p, acc, i + j, term);
            if j > 0 {
                accumulate(p, acc, i.abs_diff(j), term);
            }
        }
    }
}

/// `∫_0^ξ` in the shifted-Chebyshev basis: `b_1 = c_0/2 − c_2/4`,
/// `b_k = (c_{k−1} − c_{k+1})/(4k)`, `b_0 = −Σ_{k≥1} (−1)^k b_k` (zero at the root).
pub(super) fn integrate(p: &mut Program, c: &[NodeId]) -> NodePoly {
    if c.iter().all(|&x| p.is_zero(x)) {
        return NodePoly::new();
    }
    let n = c.len();
    let zero = p.zero();
    let get = |k: usize| if k < n { c[k] } else { zero };
    let mut b = vec![zero; n + 1];
    for (k, slot) in b.iter_mut().enumerate().skip(1) {
        *slot = if k == 1 {
            let half = p.scale(&ratio(1, 2), get(0));
            let quarter = p.scale(&ratio(1, 4), get(2));
            p.sub(half, quarter)
        } else {
            let difference = p.sub(get(k - 1), get(k + 1));
            p.scale(&ratio(1, 4 * k as i64), difference)
        };
    }
    let mut root = zero;
    for (k, &bk) in b.iter().enumerate().skip(1) {
        root = if k % 2 == 0 {
            p.sub(root, bk)
        } else {
            p.add(root, bk)
        };
    }
    // b_0 = −Σ (−1)^k b_k = Σ_{odd} b_k − Σ_{even} b_k.
    b[0] = root;
    b
}

pub(super) fn add_polys(p: &mut Program, a: &[NodeId], b: &[NodeId]) -> NodePoly {
    let zero = p.zero();
    (0..a.len().max(b.len()))
        .map(|k| p.add(*a.get(k).unwrap_or(&zero), *b.get(k).unwrap_or(&zero)))
        .collect()
}

pub(super) fn add_matrices(
    p: &mut Program,
    a: &[[NodePoly; 3]; 3],
    b: &[[NodePoly; 3]; 3],
) -> [[NodePoly; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| add_polys(p, &a[r][c], &b[r][c])))
}

pub(super) fn sum_matrices(p: &mut Program, terms: &[[[NodePoly; 3]; 3]]) -> [[NodePoly; 3]; 3] {
    let mut sum: [[NodePoly; 3]; 3] = Default::default();
    for term in terms {
        for a in 0..3 {
            for c in 0..3 {
                sum[a][c] = add_polys(p, &sum[a][c], &term[a][c]);
            }
        }
    }
    sum
}
