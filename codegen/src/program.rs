//! Straight-line programs: expression DAGs with hash-consing (common subexpressions are
//! shared), exact constant folding, and operation counting.
//!
//! Constants are exact rationals until emission, where each is rounded to `f64` once.

use std::collections::HashMap;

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
            index: HashMap::new(),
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

    /// `a − b`, simplified.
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

    /// `Σ terms`.
    pub fn sum(&mut self, terms: &[NodeId]) -> NodeId {
        let mut acc = self.zero;
        for &t in terms {
            acc = self.add(acc, t);
        }
        acc
    }

    /// The operands of an operation node.
    pub fn operands(&self, id: NodeId) -> Vec<NodeId> {
        match *self.node(id) {
            Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) => vec![a, b],
            Node::Neg(a) => vec![a],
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

    /// Number of arithmetic operations needed for `outputs` (each shared node once).
    pub fn operation_count(&self, outputs: &[NodeId]) -> usize {
        self.reachable(outputs)
            .iter()
            .enumerate()
            .filter(|&(i, &r)| r && self.is_operation(NodeId(i as u32)))
            .count()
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
}
