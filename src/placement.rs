//! First-touch placement of the large per-particle arrays.
//!
//! On a node with several memory domains (NUMA: two or more sockets) the kernel places a
//! page on the domain of the thread that first writes it. An array that the main thread
//! fills (a `resize`, a serial copy) then lives on one socket, and the rayon threads of the
//! other sockets stream it across the interconnect in every loop. The helpers here give
//! an array fresh storage whenever it must grow, and write all of that storage, the spare
//! capacity included, in a parallel loop over the same index ranges the kernels use, so
//! that each page lands near the thread that will read it. The values an array holds are
//! those a plain `resize` or copy would give: placement never changes a result.
//!
//! Rayon balances its loops by work stealing, so the thread that touches a range here is
//! the one that later works on it only as far as the split of an evenly loaded loop
//! repeats (rayon halves a range recursively, the same way in every loop of one length).
//! On one memory domain (the development machine) placement has no effect to measure.

use rayon::prelude::*;

/// Elements per parallel task when touching storage: at least one 4 KiB page of f64.
const TOUCH_LEN: usize = 1024;

/// Spare room given to fresh storage, as a fraction of the length it must hold (1/32): the
/// owned and ghost counts move by a few percent from step to step, and a growth within the
/// room keeps the placed pages.
fn room(n: usize) -> usize {
    n + n / 32 + 64
}

/// Fresh storage for `src`'s elements followed by `extra` copies of `fill` (the length is
/// `src.len() + extra`), its whole capacity written by the rayon threads. `src` may be the
/// array being replaced.
fn placed<T: Copy + Send + Sync>(src: &[T], extra: usize, fill: T) -> Vec<T> {
    let len = src.len() + extra;
    let mut fresh: Vec<T> = Vec::with_capacity(room(len));
    fresh.par_extend(src.par_iter().with_min_len(TOUCH_LEN).copied());
    let spare = fresh.capacity() - fresh.len();
    fresh.par_extend(rayon::iter::repeat_n(fill, spare).with_min_len(TOUCH_LEN));
    fresh.truncate(len);
    fresh
}

/// `v.resize(n, fill)`, with fresh placed storage when `n` exceeds the capacity.
pub fn resize<T: Copy + Send + Sync>(v: &mut Vec<T>, n: usize, fill: T) {
    if n > v.capacity() {
        let keep = v.len().min(n);
        *v = placed(&v[..keep], n - keep, fill);
    } else {
        v.resize(n, fill);
    }
}

/// Makes room for `need` elements in all (the contents are kept), with fresh placed
/// storage when the capacity is short. `fill` writes the spare room; it is never read.
pub fn reserve<T: Copy + Send + Sync>(v: &mut Vec<T>, need: usize, fill: T) {
    if need > v.capacity() {
        let len = v.len();
        let mut fresh = placed(&v[..], need.saturating_sub(len), fill);
        fresh.truncate(len);
        *v = fresh;
    }
}

/// Gives `v` fresh placed storage for its current contents when an operation has grown it
/// past the capacity it had before (`cap_before`): a `Vec`'s own growth copies and first
/// writes on the calling thread.
pub fn replace_if_grown<T: Copy + Send + Sync>(v: &mut Vec<T>, cap_before: usize, fill: T) {
    if v.capacity() > cap_before {
        *v = placed(&v[..], 0, fill);
    }
}

/// `src` reordered (element i is `src[perm[i]]`) into fresh placed storage with room for
/// `cap` elements.
pub fn gather<T: Copy + Send + Sync>(src: &[T], perm: &[usize], cap: usize) -> Vec<T> {
    let mut fresh: Vec<T> = Vec::with_capacity(room(cap.max(perm.len())));
    fresh.par_extend(perm.par_iter().with_min_len(TOUCH_LEN).map(|&p| src[p]));
    if let Some(&first) = src.first() {
        let spare = fresh.capacity() - fresh.len();
        let n = fresh.len();
        fresh.par_extend(rayon::iter::repeat_n(first, spare).with_min_len(TOUCH_LEN));
        fresh.truncate(n);
    }
    fresh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resize_keeps_the_values_of_a_plain_resize() {
        let mut a: Vec<f64> = (0..10).map(f64::from).collect();
        let mut b = a.clone();
        resize(&mut a, 5000, -1.0);
        b.resize(5000, -1.0);
        assert_eq!(a, b);
        assert!(a.capacity() >= 5000 + 5000 / 32);
        resize(&mut a, 3, 7.0);
        b.resize(3, 7.0);
        assert_eq!(a, b);
        resize(&mut a, 4, 7.0);
        b.resize(4, 7.0);
        assert_eq!(a, b);
    }

    #[test]
    fn reserve_keeps_contents_and_makes_room() {
        let mut a: Vec<u32> = (0..100).collect();
        reserve(&mut a, 10_000, 0);
        assert_eq!(a, (0..100).collect::<Vec<u32>>());
        assert!(a.capacity() >= 10_000);
        let cap = a.capacity();
        reserve(&mut a, 50, 0);
        assert_eq!(a.capacity(), cap, "enough room: the storage is kept");
    }

    #[test]
    fn replace_if_grown_keeps_contents() {
        let mut a: Vec<u64> = Vec::with_capacity(4);
        let cap = a.capacity();
        a.extend(0..1000);
        replace_if_grown(&mut a, cap, 0);
        assert_eq!(a, (0..1000).collect::<Vec<u64>>());
        let cap = a.capacity();
        replace_if_grown(&mut a, cap, 0);
        assert_eq!(a.capacity(), cap);
    }

    #[test]
    fn gather_is_the_permutation() {
        let src: Vec<i32> = (0..3000).map(|i| i * 3).collect();
        let perm: Vec<usize> = (0..3000).rev().collect();
        let g = gather(&src, &perm, 4000);
        assert_eq!(g.len(), 3000);
        assert!(g.capacity() >= 4000);
        assert!(g.iter().zip(perm.iter()).all(|(&x, &p)| x == src[p]));
        assert!(gather::<i32>(&[], &[], 10).is_empty());
    }
}
