//! Straight-line programs: expression DAGs with hash-consing (common subexpressions are
//! shared), exact constant folding, and operation counting.
//!
//! Constants are exact rationals until emission, where each is rounded to `f64` once.

use rustc_hash::FxHashMap as HashMap;

use num_traits::{One, Signed, Zero};

use crate::rational::Rational;

/// Index of a node in a [`Program`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

/// One node: an input, an exact constant, or an operation on earlier nodes.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// Generalised coordinate `q_i`.
    Coordinate(usize),
    /// The station `ξ`.
    Xi,
    /// An exact constant.
    Const(Rational),
    /// `a + b`.
    Add(NodeId, NodeId),
    /// `a − b`.
    Sub(NodeId, NodeId),
    /// `a · b`.
    Mul(NodeId, NodeId),
    /// `−a`.
    Neg(NodeId),
    /// `f(a)` for one of the SE(3) exponential's coefficient functions (a call into
    /// `ritz::se3`; not counted as an arithmetic operation).
    Call(Special, NodeId),
}

/// The scalar functions of `s = θ²` behind the closed-form SE(3) exponential
/// (`ritz::se3`): `a = sin θ/θ`, `b = (1 − cos θ)/θ²`, `c = (θ − sin θ)/θ³` and their
/// derivatives in `s`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Special {
    /// `a(s)`.
    A,
    /// `b(s)`.
    B,
    /// `c(s)`.
    C,
    /// `a'(s)`.
    DA,
    /// `b'(s)`.
    DB,
    /// `c'(s)`.
    DC,
}

impl Special {
    /// The function's name in `ritz::se3`.
    pub fn name(self) -> &'static str {
        match self {
            Special::A => "exp_a",
            Special::B => "exp_b",
            Special::C => "exp_c",
            Special::DA => "exp_da",
            Special::DB => "exp_db",
            Special::DC => "exp_dc",
        }
    }

    /// `f(s)` in `f64`, by the function generated code calls.
    pub fn evaluate(self, s: f64) -> f64 {
        match self {
            Special::A => ritz::se3::exp_a(s),
            Special::B => ritz::se3::exp_b(s),
            Special::C => ritz::se3::exp_c(s),
            Special::DA => ritz::se3::exp_da(s),
            Special::DB => ritz::se3::exp_db(s),
            Special::DC => ritz::se3::exp_dc(s),
        }
    }

    /// `f'`, for forward differentiation (only first derivatives are provided).
    pub fn derivative(self) -> Option<Special> {
        match self {
            Special::A => Some(Special::DA),
            Special::B => Some(Special::DB),
            Special::C => Some(Special::DC),
            _ => None,
        }
    }

    /// The exact value at `s = 0`: `1, 1/2, 1/6, −1/6, −1/24, −1/120`.
    pub fn at_zero(self) -> Rational {
        use crate::rational::ratio;
        match self {
            Special::A => ratio(1, 1),
            Special::B => ratio(1, 2),
            Special::C => ratio(1, 6),
            Special::DA => ratio(-1, 6),
            Special::DB => ratio(-1, 24),
            Special::DC => ratio(-1, 120),
        }
    }
}

/// An expression DAG under construction. Nodes are created in topological order.
#[derive(Debug)]
pub struct Program {
    nodes: Vec<Node>,
    index: HashMap<Node, NodeId>,
    zero: NodeId,
    one: NodeId,
}

impl Default for Program {
    fn default() -> Program {
        Program::new()
    }
}

impl Program {
    /// An empty program (holding the constants 0 and 1).
    pub fn new() -> Program {
        let mut p = Program {
            nodes: Vec::new(),
            index: HashMap::default(),
            zero: NodeId(0),
            one: NodeId(0),
        };
        p.zero = p.intern(Node::Const(Rational::zero()));
        p.one = p.intern(Node::Const(Rational::one()));
        p
    }

    fn intern(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id = NodeId(self.nodes.len() as u32);
        self.nodes.push(node.clone());
        self.index.insert(node, id);
        id
    }

    /// The node behind `id`.
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    /// Number of nodes (including unreachable ones).
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// `true` when the program holds only its two built-in constants.
    pub fn is_empty(&self) -> bool {
        self.nodes.len() <= 2
    }

    fn constant_value(&self, id: NodeId) -> Option<&Rational> {
        match self.node(id) {
            Node::Const(c) => Some(c),
            _ => None,
        }
    }

    /// The constant 0.
    pub fn zero(&self) -> NodeId {
        self.zero
    }

    /// `true` if `id` is the constant 0.
    pub fn is_zero(&self, id: NodeId) -> bool {
        id == self.zero
    }

    /// The exact constant `c`.
    pub fn constant(&mut self, c: Rational) -> NodeId {
        self.intern(Node::Const(c))
    }

    /// The input `q_i`.
    pub fn coordinate(&mut self, i: usize) -> NodeId {
        self.intern(Node::Coordinate(i))
    }

    /// The input `ξ`.
    pub fn xi(&mut self) -> NodeId {
        self.intern(Node::Xi)
    }

    /// `a + b`, simplified.
    pub fn add(&mut self, a: NodeId, b: NodeId) -> NodeId {
        if a == self.zero {
            return b;
        }
        if b == self.zero {
            return a;
        }
        if let (Some(x), Some(y)) = (self.constant_value(a), self.constant_value(b)) {
            let c = x + y;
            return self.constant(c);
        }
        if let Node::Neg(inner) = *self.node(b) {
            return self.sub(a, inner);
        }
        if let Node::Neg(inner) = *self.node(a) {
            return self.sub(b, inner);
        }
        if let Some(y) = self.constant_value(b).filter(|y| y.is_negative()).cloned() {
            let m = self.constant(-y);
            return self.sub(a, m);
        }
        if let Some(x) = self.constant_value(a).filter(|x| x.is_negative()).cloned() {
            let m = self.constant(-x);
            return self.sub(b, m);
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Add(a, b))
    }

    /// `a − b` where `a` was built as `b + δ` or `b − δ`: `δ` or `−δ` exactly, with no
    /// rounding (otherwise the plain [`Program::sub`]).
    pub fn cancel(&mut self, a: NodeId, b: NodeId) -> NodeId {
        match *self.node(a) {
            Node::Add(x, y) if x == b => y,
            Node::Add(x, y) if y == b => x,
            Node::Sub(x, y) if x == b => self.neg(y),
            // `a` stored as −(δ − b) (see `sub`): a − b = −δ.
            Node::Neg(inner) => match *self.node(inner) {
                Node::Sub(x, y) if y == b => self.neg(x),
                _ => self.sub(a, b),
            },
            _ => self.sub(a, b),
        }
    }

    /// `a − b`, simplified. Stored as `Sub(a, b)` only with `a` before `b`; otherwise as
    /// `−(b − a)`, so that `a − b` and `b − a` share one subtraction (exact: IEEE
    /// subtraction is antisymmetric), and the negation is absorbed where it is used.
    pub fn sub(&mut self, a: NodeId, b: NodeId) -> NodeId {
        if b == self.zero {
            return a;
        }
        if a == b {
            return self.zero;
        }
        if a == self.zero {
            return self.neg(b);
        }
        if let (Some(x), Some(y)) = (self.constant_value(a), self.constant_value(b)) {
            let c = x - y;
            return self.constant(c);
        }
        if let Node::Neg(inner) = *self.node(b) {
            return self.add(a, inner);
        }
        if let Some(y) = self.constant_value(b).filter(|y| y.is_negative()).cloned() {
            let m = self.constant(-y);
            return self.add(a, m);
        }
        if let Some(x) = self.constant_value(a).filter(|x| x.is_negative()).cloned() {
            // −c − b = −(c + b), keeping constants inside operations positive.
            let m = self.constant(-x);
            let s = self.add(m, b);
            return self.neg(s);
        }
        if let Node::Neg(inner) = *self.node(a) {
            // −x − b = −(x + b).
            let s = self.add(inner, b);
            return self.neg(s);
        }
        // One node for a − b and b − a: the other is its negation.
        if a > b && self.constant_value(a).is_none() && self.constant_value(b).is_none() {
            let d = self.intern(Node::Sub(b, a));
            return self.intern(Node::Neg(d));
        }
        self.intern(Node::Sub(a, b))
    }

    /// `−a`, simplified.
    pub fn neg(&mut self, a: NodeId) -> NodeId {
        if a == self.zero {
            return a;
        }
        if let Some(x) = self.constant_value(a) {
            let c = -x;
            return self.constant(c);
        }
        match *self.node(a) {
            Node::Neg(inner) => inner,
            Node::Sub(x, y) => self.sub(y, x),
            _ => self.intern(Node::Neg(a)),
        }
    }

    /// `a · b`, simplified (`0·x = 0`, `1·x = x`, `−1·x = −x`, constants folded,
    /// a negation pulled out of the product).
    pub fn mul(&mut self, a: NodeId, b: NodeId) -> NodeId {
        if a == self.zero || b == self.zero {
            return self.zero;
        }
        if a == self.one {
            return b;
        }
        if b == self.one {
            return a;
        }
        match (
            self.constant_value(a).cloned(),
            self.constant_value(b).cloned(),
        ) {
            (Some(x), Some(y)) => return self.constant(x * y),
            (Some(x), None) if (-&x).is_one() => return self.neg(b),
            (None, Some(y)) if (-&y).is_one() => return self.neg(a),
            (Some(x), None) if x.is_negative() => {
                let m = self.constant(-x);
                let p = self.mul(m, b);
                return self.neg(p);
            }
            (None, Some(y)) if y.is_negative() => {
                let m = self.constant(-y);
                let p = self.mul(a, m);
                return self.neg(p);
            }
            _ => {}
        }
        if let Node::Neg(inner) = *self.node(a) {
            let p = self.mul(inner, b);
            return self.neg(p);
        }
        if let Node::Neg(inner) = *self.node(b) {
            let p = self.mul(a, inner);
            return self.neg(p);
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Mul(a, b))
    }

    /// `c · a` for an exact constant `c`.
    pub fn scale(&mut self, c: &Rational, a: NodeId) -> NodeId {
        let k = self.constant(c.clone());
        self.mul(k, a)
    }

    /// `f(a)`, folded to the exact value at `a = 0`.
    pub fn call(&mut self, f: Special, a: NodeId) -> NodeId {
        if a == self.zero {
            return self.constant(f.at_zero());
        }
        self.intern(Node::Call(f, a))
    }

    /// `Σ terms`.
    pub fn sum(&mut self, terms: &[NodeId]) -> NodeId {
        let mut acc = self.zero;
        for &t in terms {
            acc = self.add(acc, t);
        }
        acc
    }

    /// `Σ terms`, added pairwise (a balanced tree): the same operations as [`Program::sum`]
    /// with a critical path of `⌈log2 n⌉` additions instead of `n − 1`, and a rounding
    /// bound of `⌈log2 n⌉ ε Σ|terms|` instead of `(n − 1) ε Σ|terms|`.
    pub fn sum_pairwise(&mut self, terms: &[NodeId]) -> NodeId {
        match terms {
            [] => self.zero,
            [t] => *t,
            _ => {
                let (left, right) = terms.split_at(terms.len() / 2);
                let a = self.sum_pairwise(left);
                let b = self.sum_pairwise(right);
                self.add(a, b)
            }
        }
    }

    /// The operands of an operation node.
    pub fn operands(&self, id: NodeId) -> Vec<NodeId> {
        match *self.node(id) {
            Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) => vec![a, b],
            Node::Neg(a) | Node::Call(_, a) => vec![a],
            _ => Vec::new(),
        }
    }

    /// Marks every node reachable from `outputs`.
    pub fn reachable(&self, outputs: &[NodeId]) -> Vec<bool> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<NodeId> = outputs.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id.0 as usize], true) {
                continue;
            }
            stack.extend(self.operands(id));
        }
        seen
    }

    /// The value of every node at `(ξ, q)` in `f64`, in one pass (constants rounded once,
    /// calls through `ritz::se3`): for checks and estimates at generation time.
    pub fn evaluate(&self, xi: f64, q: &[f64]) -> Vec<f64> {
        let mut values: Vec<f64> = Vec::with_capacity(self.nodes.len());
        for node in &self.nodes {
            let v = |id: &NodeId| values[id.0 as usize];
            let value = match node {
                Node::Coordinate(i) => q[*i],
                Node::Xi => xi,
                Node::Const(c) => crate::rational::to_f64(c),
                Node::Add(a, b) => v(a) + v(b),
                Node::Sub(a, b) => v(a) - v(b),
                Node::Mul(a, b) => v(a) * v(b),
                Node::Neg(a) => -v(a),
                Node::Call(f, a) => f.evaluate(v(a)),
            };
            values.push(value);
        }
        values
    }

    /// Number of arithmetic operations needed for `outputs` (each shared node once).
    pub fn operation_count(&self, outputs: &[NodeId]) -> usize {
        self.reachable(outputs)
            .iter()
            .enumerate()
            .filter(|&(i, &r)| r && self.is_operation(NodeId(i as u32)))
            .count()
    }

    /// The critical path of `outputs`: the most operations on any chain from an input to
    /// an output (a call counts as one).
    pub fn depth(&self, outputs: &[NodeId]) -> usize {
        let reachable = self.reachable(outputs);
        let mut depth = vec![0usize; self.nodes.len()];
        for (index, &is_reachable) in reachable.iter().enumerate() {
            if !is_reachable {
                continue;
            }
            let id = NodeId(index as u32);
            let inner = self
                .operands(id)
                .iter()
                .map(|o| depth[o.0 as usize])
                .max()
                .unwrap_or(0);
            let own =
                usize::from(self.is_operation(id) || matches!(self.nodes[index], Node::Call(..)));
            depth[index] = inner + own;
        }
        outputs
            .iter()
            .map(|o| depth[o.0 as usize])
            .max()
            .unwrap_or(0)
    }

    /// Number of `ritz::se3` calls needed for `outputs`.
    pub fn call_count(&self, outputs: &[NodeId]) -> usize {
        self.reachable(outputs)
            .iter()
            .enumerate()
            .filter(|&(i, &r)| r && matches!(self.nodes[i], Node::Call(..)))
            .count()
    }

    /// Forward differentiation: `∂/∂q_wrt` of each of `outputs`, as new nodes (the
    /// chain rule node by node, in topological order, over the cone of `outputs`).
    ///
    /// # Panics
    /// On a call whose derivative is not provided (second derivatives).
    pub fn derivative(&mut self, outputs: &[NodeId], wrt: usize) -> Vec<NodeId> {
        let reachable = self.reachable(outputs);
        let mut d: Vec<NodeId> = vec![self.zero; reachable.len()];
        for (index, &is_reachable) in reachable.iter().enumerate() {
            if !is_reachable {
                continue;
            }
            d[index] = match self.nodes[index].clone() {
                Node::Coordinate(i) if i == wrt => self.one,
                Node::Coordinate(_) | Node::Xi | Node::Const(_) => self.zero,
                Node::Add(a, b) => self.add(d[a.0 as usize], d[b.0 as usize]),
                Node::Sub(a, b) => self.sub(d[a.0 as usize], d[b.0 as usize]),
                Node::Mul(a, b) => {
                    let left = self.mul(d[a.0 as usize], b);
                    let right = self.mul(a, d[b.0 as usize]);
                    self.add(left, right)
                }
                Node::Neg(a) => self.neg(d[a.0 as usize]),
                Node::Call(f, a) => {
                    let da = d[a.0 as usize];
                    if self.is_zero(da) {
                        self.zero
                    } else {
                        let g = f.derivative().expect("first derivatives only");
                        let fa = self.call(g, a);
                        self.mul(fa, da)
                    }
                }
            };
        }
        outputs.iter().map(|id| d[id.0 as usize]).collect()
    }

    /// `true` for `Add`, `Sub`, `Mul`, `Neg`.
    pub fn is_operation(&self, id: NodeId) -> bool {
        matches!(
            self.node(id),
            Node::Add(..) | Node::Sub(..) | Node::Mul(..) | Node::Neg(_)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rational::{int, ratio};

    #[test]
    fn sharing_folding_and_counting() {
        let mut p = Program::new();
        let q0 = p.coordinate(0);
        let q1 = p.coordinate(1);
        let a = p.mul(q0, q1);
        let b = p.mul(q1, q0);
        assert_eq!(a, b, "commutative products are shared");
        let half = p.constant(ratio(1, 2));
        let two = p.constant(int(2));
        let one = p.mul(half, two);
        assert_eq!(p.mul(one, a), a, "constants fold exactly");
        let minus = p.constant(int(-1));
        let na = p.mul(minus, a);
        let s = p.add(q0, na);
        assert!(matches!(p.node(s), Node::Sub(..)));
        let zero = p.sub(a, b);
        assert!(p.is_zero(zero));
        assert_eq!(p.operation_count(&[s, a]), 2);
    }

    /// Evaluates node `id` at `q` in `f64` (calls through `ritz::se3`).
    fn value(p: &Program, id: NodeId, q: &[f64]) -> f64 {
        match p.node(id) {
            Node::Coordinate(i) => q[*i],
            Node::Xi => 0.5,
            Node::Const(c) => crate::rational::to_f64(c),
            Node::Add(a, b) => value(p, *a, q) + value(p, *b, q),
            Node::Sub(a, b) => value(p, *a, q) - value(p, *b, q),
            Node::Mul(a, b) => value(p, *a, q) * value(p, *b, q),
            Node::Neg(a) => -value(p, *a, q),
            Node::Call(f, a) => f.evaluate(value(p, *a, q)),
        }
    }

    #[test]
    fn forward_derivatives_and_calls() {
        // f = q0 q1 + b(q0² + q1²) · q1 − a(q0²): ∂f/∂q_i against central differences.
        let mut p = Program::new();
        let (q0, q1) = (p.coordinate(0), p.coordinate(1));
        let product = p.mul(q0, q1);
        let (s0, s1) = (p.mul(q0, q0), p.mul(q1, q1));
        let s = p.add(s0, s1);
        let b = p.call(Special::B, s);
        let a = p.call(Special::A, s0);
        let bq = p.mul(b, q1);
        let sum = p.add(product, bq);
        let f = p.sub(sum, a);
        let q = [0.7, -1.3];
        for i in 0..2 {
            let d = p.derivative(&[f], i)[0];
            let h = 1e-6;
            let (mut plus, mut minus) = (q, q);
            plus[i] += h;
            minus[i] -= h;
            let fd = (value(&p, f, &plus) - value(&p, f, &minus)) / (2.0 * h);
            assert!((value(&p, d, &q) - fd).abs() < 1e-8, "∂/∂q{i}");
        }
        // A call of the constant 0 folds to its exact value; its derivative is 0.
        let zero = p.zero();
        let c0 = p.call(Special::C, zero);
        assert_eq!(p.node(c0), &Node::Const(crate::rational::ratio(1, 6)));
        let dc0 = p.derivative(&[c0], 0)[0];
        assert!(p.is_zero(dc0));
        assert_eq!(p.call_count(&[f]), 2);
        // `cancel` undoes an addition exactly.
        let h_plus = p.add(q1, product);
        assert_eq!(p.cancel(h_plus, q1), product);
    }
}
