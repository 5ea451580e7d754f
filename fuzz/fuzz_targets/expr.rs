//! Deeper fuzzing of scene expressions (regions, initial fields): `just fuzz expr 600`. Any
//! text must parse or be refused, and a parsed expression must evaluate to a value or an error
//! at a few points — never panic or overflow the stack.
#![no_main]

use libfuzzer_sys::fuzz_target;
use verisph::scene::expr::Expr;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(e) = Expr::parse(text) else {
        return;
    };
    for x in [[0.0, 0.0], [0.5, -1.0], [1e300, f64::NAN]] {
        let _ = e.number(&x);
        let _ = e.boolean(&x);
    }
});
