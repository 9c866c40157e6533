fn main() {
    for _ in 0..5 { let r = mason_sim::scenarios::hold(mason_sim::SimConfig::default()).unwrap(); println!("{}", r.steps_per_s); }
}
