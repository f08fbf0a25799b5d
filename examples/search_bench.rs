//! The neighbour search alone: a jittered cubic lattice (spacing 1) in a box, the particles in
//! cell order as the solver keeps them, searched at radius 2.1 (the seed case's r_e / d_p).
//!
//!     cargo run --release --example search_bench -- [PARTICLES_PER_EDGE] [REPEATS]
//!
//! Prints the medians over REPEATS searches (default 40) of the grid's build and of the
//! list's, in ns per neighbour pair, with the pairs per particle. One thread.
use mpsflow::neighbor::{build_list, CellGrid, NeighborList};
use mpsflow::Vector;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let edge: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(40);
    let repeats: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(40);
    let radius = 2.1;
    // A reproducible jitter of +-0.05 (a 64-bit LCG).
    let mut s = 12345u64;
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut pos = Vec::with_capacity(edge * edge * edge * 2);
    for z in 0..2 * edge {
        for y in 0..edge {
            for x in 0..edge {
                let p = [x, y, z].map(|c| c as f64 + 0.5);
                pos.push(Vector::<3>::new(
                    p[0] + 0.1 * rnd(),
                    p[1] + 0.1 * rnd(),
                    p[2] + 0.1 * rnd(),
                ));
            }
        }
    }
    let n = pos.len();
    let ids: Vec<u64> = (0..n as u64).collect();
    let order = CellGrid::build(&pos, &ids, radius).cell_order(n);
    let pos: Vec<Vector<3>> = order.iter().map(|&i| pos[i]).collect();
    let ids: Vec<u64> = order.iter().map(|&i| i as u64).collect();
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("search_bench: cannot start a thread: {e}");
            std::process::exit(1);
        }
    };
    pool.install(|| {
        let mut grid = CellGrid::empty();
        let mut list = NeighborList::default();
        let (mut tg, mut tl) = (Vec::new(), Vec::new());
        for _ in 0..repeats {
            let t = Instant::now();
            grid.rebuild(&pos, &ids, radius);
            tg.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            build_list(&pos, n, radius, &grid, &mut list, |_| true);
            tl.push(t.elapsed().as_secs_f64());
        }
        let pairs = list.pairs() as f64;
        let (g, l) = (median(tg) * 1e9 / pairs, median(tl) * 1e9 / pairs);
        println!(
            "{n} particles, {:.2} pairs per particle: grid {g:.3} + list {l:.3} = {:.3} ns per pair",
            pairs / n as f64,
            g + l
        );
    });
}
