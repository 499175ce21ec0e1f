//! Benchmark: painted accuracy of `fly` against the waypoint-chasing baseline, in wind.
//!
//! The same executive (`muralist::fly`) flies the same plan in the simulator in lock-step (so
//! each figure is exactly reproducible), once with fly's control law and once with the
//! baseline (`--controller waypoint`: a position setpoint moving along the path at the same
//! speed, the valve at the plan's trigger points), at mean wind 0, 2, 4 and 6 m/s along the wall
//! with gusts (standard deviation) of half that. `score` measures the paint log. Prints a
//! markdown table for docs/benchmarks.md (`muralist::fly::run::accuracy`); the same at 2, 4
//! and 6 m/s with gusts *peaking* at half the wind (standard deviation a fifth:
//! `peak_gust_table`); that and calm air over eight seeds, means and ranges (`seeds_table`:
//! one seed's figure moves by a fifth with any change of timing); then the ends before and after the crew calibrates the valve from
//! `score`'s fit (`calibration_table`).

fn main() {
    print!("{}", muralist::fly::run::accuracy::table());
    println!();
    print!("{}", muralist::fly::run::accuracy::peak_gust_table());
    println!();
    print!("{}", muralist::fly::run::accuracy::seeds_table());
    println!();
    print!("{}", muralist::fly::run::accuracy::calibration_table());
}
