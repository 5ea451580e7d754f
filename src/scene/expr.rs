//! Expressions in scene files (`x*x + y*y <= 1`, `-100*x`), evaluated with evalexpr.
//! Variables: x, y (and z in 3D); constants: pi; functions: evalexpr's `math::*`.

use evalexpr::{
    build_operator_tree, ContextWithMutableVariables, DefaultNumericTypes, HashMapContext, Node,
    Value,
};

pub struct Expr {
    source: String,
    node: Node<DefaultNumericTypes>,
}

impl Expr {
    pub fn parse(source: &str) -> Result<Self, String> {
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
    use super::Expr;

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
