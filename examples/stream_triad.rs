//! STREAM triad, a[i] = b[i] + s c[i], on arrays far larger than the caches: the memory
//! bandwidth that the benchmark's matrix-vector figure is read against.
//!
//!     cargo run --release --example stream_triad -- [THREADS] [MIB_PER_ARRAY]
//!
//! Prints the best of 20 triads in GB/s, counting 24 bytes per element (two reads and one
//! write, as STREAM counts them), for THREADS rayon threads (default 1) and arrays of
//! MIB_PER_ARRAY MiB each (default 256).
use rayon::prelude::*;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let threads: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(1);
    let mib: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(256);
    let n = mib * (1 << 20) / 8;
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("stream_triad: cannot start {threads} threads: {e}");
            std::process::exit(1);
        }
    };
    let best = pool.install(|| {
        // First touch by the threads that will use each part.
        let mut a: Vec<f64> = (0..n).into_par_iter().map(|_| 0.0).collect();
        let b: Vec<f64> = (0..n).into_par_iter().map(|i| i as f64).collect();
        let c: Vec<f64> = (0..n).into_par_iter().map(|i| (n - i) as f64).collect();
        let s = 3.0;
        let mut best = f64::INFINITY;
        for _ in 0..20 {
            let t = Instant::now();
            a.par_chunks_mut(1 << 16)
                .zip(b.par_chunks(1 << 16).zip(c.par_chunks(1 << 16)))
                .for_each(|(a, (b, c))| {
                    for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                        *a = b + s * c;
                    }
                });
            best = best.min(t.elapsed().as_secs_f64());
        }
        // Keep the result live.
        if a[n / 2] != (n / 2) as f64 + s * (n - n / 2) as f64 {
            eprintln!("stream_triad: wrong result");
            std::process::exit(1);
        }
        best
    });
    println!("{:.2}", 24.0 * n as f64 / best / 1e9);
}
