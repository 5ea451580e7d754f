//! insta snapshot of the exact kernel table (σ_d derived in rationals, smoothness order): a
//! reviewed record that changes only when a kernel's definition does.

use verisph::kernel::{KernelName, RadialKernel};
use verisph::verify::kernels::{exact_sigma, smoothness_order};
use verisph::with_kernel;

#[test]
fn exact_kernel_table() {
    let mut out = String::new();
    for k in KernelName::ALL {
        for dim in 1..=3 {
            let shape = with_kernel!(k, kk => kk.exact_shape(dim));
            if let Some(s) = shape {
                let (c, p) = exact_sigma(&s, dim);
                let sigma = if p == 0 {
                    format!("{c}")
                } else {
                    format!("{}/({}π)", c.numer(), c.denom())
                };
                out.push_str(&format!(
                    "{:<15} {dim}D  σ = {sigma:<12} C^{}  second moment ∫q²w dV / ∫w dV = {}\n",
                    k.as_str(),
                    smoothness_order(&s).map(|o| o as i64).unwrap_or(-1),
                    s.moment(dim + 1) / s.moment(dim - 1)
                ));
            }
        }
    }
    insta::assert_snapshot!(out);
}
