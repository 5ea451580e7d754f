//! Expressions in scene files (`x*x + y*y <= 1`, `-100*x`), evaluated with evalexpr.
//! Variables: x, y (and z in 3D); constants: pi; functions: evalexpr's `math::*`.

use evalexpr::{
    build_operator_tree, ContextWithMutableVariables, DefaultNumericTypes, HashMapContext, Node,
    Value,
};

/// Longest expression accepted, in bytes.
pub const MAX_LEN: usize = 2000;
/// Deepest parenthesis nesting accepted.
pub const MAX_DEPTH: usize = 64;

pub struct Expr {
    source: String,
    node: Node<DefaultNumericTypes>,
}

impl Expr {
    pub fn parse(source: &str) -> Result<Self, String> {
        // The parser and the evaluator recurse: a deeply nested expression would overflow the
        // stack (a crash, not an error), so nesting and length are bounded first.
        if source.len() > MAX_LEN {
            return Err(format!(
                "expression of {} characters: longer than {MAX_LEN}",
                source.len()
            ));
        }
        let mut depth = 0usize;
        for c in source.chars() {
            match c {
                '(' => {
                    depth += 1;
                    if depth > MAX_DEPTH {
                        return Err(format!(
                            "expression nested deeper than {MAX_DEPTH} parentheses"
                        ));
                    }
                }
                ')' => depth = depth.saturating_sub(1),
                _ => {}
            }
        }
        let node = build_operator_tree::<DefaultNumericTypes>(source)
            .map_err(|e| format!("cannot parse expression \"{source}\": {e}"))?;
        Ok(Expr {
            source: source.to_string(),
            node,
        })
    }

    fn context(&self, x: &[f64]) -> Result<HashMapContext<DefaultNumericTypes>, String> {
        let mut c = HashMapContext::<DefaultNumericTypes>::new();
        for (name, v) in ["x", "y", "z"].iter().zip(x) {
            c.set_value((*name).into(), Value::Float(*v))
                .map_err(|e| e.to_string())?;
        }
        c.set_value("pi".into(), Value::Float(std::f64::consts::PI))
            .map_err(|e| e.to_string())?;
        Ok(c)
    }

    pub fn number(&self, x: &[f64]) -> Result<f64, String> {
        let c = self.context(x)?;
        self.node
            .eval_number_with_context(&c)
            .map_err(|e| format!("expression \"{}\": {e}", self.source))
    }

    pub fn boolean(&self, x: &[f64]) -> Result<bool, String> {
        let c = self.context(x)?;
        self.node
            .eval_boolean_with_context(&c)
            .map_err(|e| format!("expression \"{}\" (must be a condition): {e}", self.source))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The longest accepted chain and the deepest accepted nesting evaluate (no stack
    /// overflow); one more is an error that names the limit.
    #[test]
    fn nesting_and_length_are_bounded_before_parsing() {
        let chain = format!("x{}", "+1".repeat((MAX_LEN - 1) / 2));
        assert!(chain.len() <= MAX_LEN);
        let v = Expr::parse(&chain).unwrap().number(&[0.5, 0.0]).unwrap();
        assert_eq!(v, 0.5 + ((MAX_LEN - 1) / 2) as f64);
        let nested = format!("{}x{}", "(".repeat(MAX_DEPTH), ")".repeat(MAX_DEPTH));
        assert_eq!(
            Expr::parse(&nested).unwrap().number(&[2.0, 0.0]).unwrap(),
            2.0
        );
        let e = Expr::parse(&format!("({nested})")).err().unwrap();
        assert!(e.contains("deeper than 64"), "{e}");
        let e = Expr::parse(&format!("{chain}+1+1")).err().unwrap();
        assert!(e.contains("longer than 2000"), "{e}");
        let e = Expr::parse("x/(").err().unwrap();
        assert!(e.contains("cannot parse"), "{e}");
    }

    #[test]
    fn evaluates_regions_and_fields() {
        let e = Expr::parse("x*x + y*y <= 1").unwrap();
        assert!(e.boolean(&[0.5, 0.5]).unwrap());
        assert!(!e.boolean(&[1.5, 0.5]).unwrap());
        let f = Expr::parse("-100*x + math::cosh(0.0) + pi").unwrap();
        assert!(
            (f.number(&[0.1, 0.0]).unwrap() - (-10.0 + 1.0 + std::f64::consts::PI)).abs() < 1e-12
        );
        assert!(Expr::parse("x + (2").is_err());
    }
}
