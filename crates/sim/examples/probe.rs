fn main() {
    for it in [4usize, 6, 8, 12, 16] { for sub in [1usize] {
        let mut c = mason_sim::SimConfig::default(); c.solver_iterations = it; c.solver_substeps = sub;
        let r = mason_sim::scenarios::hold(c).unwrap();
        println!("it {it} sub {sub} {}", serde_json::to_string(&r).unwrap());
    }}
}
