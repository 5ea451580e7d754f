use verisph::scene::Scene;
use verisph::sim::Simulation;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (scene, _) = Scene::load(&args[1], &args[2..]).unwrap();
    let mut sim = Simulation::new(scene).unwrap();
    let mut s = 0;
    loop {
        if let Err(e) = sim.step(1.0) {
            println!("{e}");
            break;
        }
        s += 1;
        if s % 40 == 0 {
            let n = sim.parts.n_fluid;
            let (mut vm, mut iv) = (0.0, 0);
            for i in 0..n {
                let v = sim.parts.velocity[i];
                let m = (v[0] * v[0] + v[1] * v[1]).sqrt();
                if m > vm {
                    vm = m;
                    iv = i;
                }
            }
            let x = sim.parts.position[iv];
            let wr: Vec<f64> = sim.parts.density[n..].to_vec();
            let wmax = wr.iter().cloned().fold(0.0, f64::max);
            println!("step {s} t {:.3e} dt {:.2e} max|v| {vm:.3} at {iv} x {:?} v {:?} rho {:.2} a {:?} wall rho max {wmax:.1}", sim.t, sim.adaptive_dt().0, x, sim.parts.velocity[iv], sim.parts.density[iv], sim.rates.accel[iv]);
        }
        if s > 800 {
            break;
        }
    }
}
