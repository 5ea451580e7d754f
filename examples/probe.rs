use verisph::scene::Scene;
use verisph::sim::Simulation;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (scene, _) = Scene::load(&args[1], &args[2..]).unwrap();
    let mut sim = Simulation::new(scene).unwrap();
    sim.ensure_rates().unwrap();
    println!(
        "rho {:?} h {:?} om {:?} nbrs {}",
        &sim.parts.density[..3],
        &sim.hs[..3],
        &sim.omega[..3],
        sim.nl.of(0).len()
    );
}
