fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rec = verisph::output::mcap::read(std::path::Path::new(&args[1])).unwrap();
    let idx: usize = args[2].parse().unwrap();
    let f = &rec.frames[idx.min(rec.frames.len() - 1)];
    println!("x,y,p,kind,t");
    for i in 0..f.x.len() {
        println!(
            "{},{},{},{},{}",
            f.x[i], f.y[i], f.pressure[i], f.kind[i], f.t
        );
    }
}
