//! The halo's build, refresh and migration on one rank (the serial communicator).

use super::*;

/// A lattice of n^D particles at 0.5, 1.5, ... along each axis (in the box [0, n)^D),
/// with ids not equal to the indices, mixed kinds and distinct values in every field.
fn lattice<const D: usize>(n: usize) -> Particles<D> {
    let mut p = Particles::<D>::default();
    for i in 0..n.pow(D as u32) {
        let x = Vector::<D>::from_fn(|k, _| ((i / n.pow(k as u32)) % n) as f64 + 0.5);
        let kind = [Kind::Fluid, Kind::Wall, Kind::Dummy][i % 3];
        let fluid = if kind == Kind::Fluid { 0 } else { -1 };
        let id = 1000 + 7 * i as u64;
        p.push(x, kind, fluid, id);
        p.vel[i] = Vector::<D>::from_fn(|k, _| i as f64 + 0.1 * k as f64 + 0.01);
        p.pressure[i] = 0.5 * i as f64 - 3.0;
        if kind == Kind::Dummy {
            p.partner[i] = id - 7;
        }
    }
    p
}

fn periodic<const D: usize>(axes: [bool; D], n: usize) -> Periodic {
    Periodic {
        axes: axes.to_vec(),
        lo: vec![0.0; D],
        hi: vec![n as f64; D],
    }
}

fn build<const D: usize>(p: &mut Particles<D>, per: &Periodic, depth: f64) -> Halo {
    let mut halo = Halo::default();
    halo.build(p, &Slabs::single(), per, &Comm::serial(), |_| depth);
    halo
}

/// (id, position bits) of every ghost, sorted.
fn ghost_set<const D: usize>(p: &Particles<D>) -> Vec<(u64, Vec<u64>)> {
    let mut v: Vec<_> = (p.n_owned..p.len())
        .map(|g| (p.id[g], p.pos[g].iter().map(|x| x.to_bits()).collect()))
        .collect();
    v.sort();
    v
}

/// By brute force: every translate of an owned particle by -1, 0 or +1 period along each
/// periodic axis (not all 0) that lands within `depth` outside the box, as (id, bits).
fn expected_images<const D: usize>(
    p: &Particles<D>,
    per: &Periodic,
    depth: impl Fn(Kind) -> f64,
) -> Vec<(u64, Vec<u64>)> {
    let mut v = Vec::new();
    for i in 0..p.n_owned {
        let d = depth(p.kind[i]);
        'combo: for c in 1..3usize.pow(D as u32) {
            let mut y = p.pos[i];
            for k in 0..D {
                let s = (c / 3usize.pow(k as u32)) % 3; // 0: none, 1: +len, 2: -len
                if s == 0 {
                    continue;
                }
                if !per.axes[k] {
                    continue 'combo;
                }
                y[k] += if s == 1 { per.len(k) } else { -per.len(k) };
                if y[k] < per.lo[k] - d || y[k] >= per.hi[k] + d {
                    continue 'combo;
                }
            }
            v.push((p.id[i], y.iter().map(|x| x.to_bits()).collect()));
        }
    }
    v.sort();
    v
}

/// Each image's source comes before it and has its id, kind and fields, and the image
/// sits exactly one period away along the image's axis and nowhere else.
fn check_image_pairs<const D: usize>(p: &Particles<D>, halo: &Halo) {
    assert_eq!(halo.n_lo + halo.n_hi, 0);
    assert_eq!(halo.ghosts(), p.len() - p.n_owned);
    assert_eq!(halo.image_pairs(p.n_owned).count(), halo.images.len());
    for (m, (g, src)) in halo.image_pairs(p.n_owned).enumerate() {
        assert_eq!(g, p.n_owned + m);
        assert!(src < g, "image {g} of a later particle {src}");
        assert_eq!(p.id[g], p.id[src]);
        assert_eq!(p.kind[g], p.kind[src]);
        assert_eq!(p.fluid[g], p.fluid[src]);
        assert_eq!(p.partner[g], p.partner[src]);
        assert_eq!(p.vel[g], p.vel[src]);
        assert_eq!(p.pressure[g].to_bits(), p.pressure[src].to_bits());
        let im = halo.images[m];
        let k = im.axis as usize;
        assert_eq!(im.shift.abs(), 4.0, "every box here is 4 wide");
        for a in 0..D {
            let want = if a == k {
                p.pos[src][a] + im.shift
            } else {
                p.pos[src][a]
            };
            assert_eq!(p.pos[g][a], want, "image {g} axis {a}");
        }
    }
}

#[test]
fn build_without_periodic_axes_makes_no_ghosts() {
    let mut p = lattice::<2>(4);
    let before = p.clone();
    let halo = build(&mut p, &Periodic::none(2), 1.5);
    assert_eq!(halo.ghosts(), 0);
    assert!(halo.send_lo.is_empty() && halo.send_hi.is_empty());
    assert_eq!(p.len(), 16);
    assert_eq!(p.n_owned, 16);
    assert_eq!(p.pos, before.pos);
    assert_eq!(p.id, before.id);
}

#[test]
fn build_periodic_x_makes_the_images_within_depth() {
    let mut p = lattice::<2>(4);
    let per = periodic([true, false], 4);
    let want = expected_images(&p, &per, |_| 1.5);
    let halo = build(&mut p, &per, 1.5);
    assert_eq!(p.n_owned, 16);
    assert!(!want.is_empty());
    assert_eq!(ghost_set(&p), want);
    assert!(halo.images.iter().all(|im| im.axis == 0));
    check_image_pairs(&p, &halo);
}

#[test]
fn build_periodic_vertical_on_one_rank_makes_images() {
    let mut p = lattice::<2>(4);
    let per = periodic([false, true], 4);
    assert!(!per.ring(1));
    let want = expected_images(&p, &per, |_| 1.5);
    let halo = build(&mut p, &per, 1.5);
    assert!(!want.is_empty());
    assert_eq!(ghost_set(&p), want);
    assert!(halo.images.iter().all(|im| im.axis == 1));
    check_image_pairs(&p, &halo);
}

#[test]
fn build_two_periodic_axes_makes_corner_images() {
    let mut p = lattice::<2>(4);
    let per = periodic([true, true], 4);
    let want = expected_images(&p, &per, |_| 1.5);
    let halo = build(&mut p, &per, 1.5);
    assert_eq!(ghost_set(&p), want);
    // Corners: ghosts outside the box along both axes.
    let outside = |x: f64| !(0.0..4.0).contains(&x);
    let corners = (p.n_owned..p.len())
        .filter(|&g| outside(p.pos[g][0]) && outside(p.pos[g][1]))
        .count();
    let want_corners = want
        .iter()
        .filter(|(_, b)| b.iter().all(|&x| outside(f64::from_bits(x))))
        .count();
    assert!(want_corners > 0);
    assert_eq!(corners, want_corners);
    check_image_pairs(&p, &halo);
}

#[test]
fn build_three_periodic_axes_in_3d_matches_brute_force() {
    let mut p = lattice::<3>(4);
    let per = periodic([true, true, true], 4);
    let want = expected_images(&p, &per, |_| 1.5);
    let halo = build(&mut p, &per, 1.5);
    assert_eq!(p.n_owned, 64);
    assert_eq!(ghost_set(&p), want);
    check_image_pairs(&p, &halo);
}

#[test]
fn build_uses_the_depth_of_each_kind() {
    let mut p = lattice::<2>(4);
    let per = periodic([true, true], 4);
    let depth = |k: Kind| match k {
        Kind::Fluid => 1.5,
        Kind::Wall => 0.0,
        Kind::Dummy => 0.75,
    };
    let want = expected_images(&p, &per, depth);
    let mut halo = Halo::default();
    halo.build(&mut p, &Slabs::single(), &per, &Comm::serial(), depth);
    assert_eq!(ghost_set(&p), want);
    assert!((p.n_owned..p.len()).all(|g| p.kind[g] != Kind::Wall));
    assert!((p.n_owned..p.len()).any(|g| p.kind[g] == Kind::Dummy));
    check_image_pairs(&p, &halo);
}

#[test]
fn rebuild_replaces_the_old_ghosts() {
    let mut p = lattice::<2>(4);
    let per = periodic([true, true], 4);
    let mut halo = build(&mut p, &per, 1.5);
    let first = ghost_set(&p);
    halo.build(&mut p, &Slabs::single(), &per, &Comm::serial(), |_| 1.5);
    assert_eq!(ghost_set(&p), first);
    assert_eq!(halo.ghosts(), first.len());
    // A thinner halo: fewer ghosts, none left over from the first layer.
    halo.build(&mut p, &Slabs::single(), &per, &Comm::serial(), |_| 0.75);
    assert_eq!(ghost_set(&p), expected_images(&p, &per, |_| 0.75));
    assert!(halo.ghosts() < first.len());
    check_image_pairs(&p, &halo);
}

/// Owned value of each id.
fn by_id<T: Copy, const D: usize>(p: &Particles<D>, f: &[T]) -> std::collections::HashMap<u64, T> {
    (0..p.n_owned).map(|i| (p.id[i], f[i])).collect()
}

#[test]
fn forward_copies_scalars_to_every_image() {
    let comm = Comm::serial();
    let mut p = lattice::<2>(4);
    let halo = build(&mut p, &periodic([true, true], 4), 1.5);
    let n = p.n_owned;
    let mut f: Vec<f64> = (0..p.len())
        .map(|i| if i < n { i as f64 * 1.25 } else { f64::NAN })
        .collect();
    let owned = f[..n].to_vec();
    halo.forward(&comm, n, &mut f);
    assert_eq!(&f[..n], &owned[..]);
    let want = by_id(&p, &f);
    for (g, src) in halo.image_pairs(n) {
        assert_eq!(f[g], f[src]);
        assert_eq!(f[g], want[&p.id[g]]);
    }
    assert!(f.iter().all(|x| !x.is_nan()));
}

#[test]
fn forward_bool_copies_flags_to_every_image() {
    let comm = Comm::serial();
    let mut p = lattice::<2>(4);
    let halo = build(&mut p, &periodic([true, true], 4), 1.5);
    let n = p.n_owned;
    // Owned flags by index; ghosts start as the opposite of their source's.
    let flag = |i: usize| i.is_multiple_of(2) || i == 5;
    let owner: std::collections::HashMap<u64, usize> = (0..n).map(|i| (p.id[i], i)).collect();
    let mut f: Vec<bool> = (0..p.len())
        .map(|j| flag(owner[&p.id[j]]) == (j < n))
        .collect();
    halo.forward_bool(&comm, n, &mut f);
    assert!((0..n).all(|i| f[i] == flag(i)));
    let want = by_id(&p, &f);
    for (g, src) in halo.image_pairs(n) {
        assert_eq!(f[g], f[src]);
        assert_eq!(f[g], want[&p.id[g]]);
    }
}

#[test]
fn forward_vectors_positions_reproduces_the_built_images() {
    let comm = Comm::serial();
    let mut p = lattice::<2>(4);
    let halo = build(&mut p, &periodic([true, true], 4), 1.5);
    let n = p.n_owned;
    let mut x = p.pos.clone();
    for v in &mut x[n..] {
        *v = Vector::<2>::repeat(f64::NAN);
    }
    halo.forward_vectors(&comm, n, &mut x, true);
    assert_eq!(x, p.pos);
}

#[test]
fn forward_vectors_shifts_positions_only_when_asked() {
    let comm = Comm::serial();
    let mut p = lattice::<2>(4);
    let halo = build(&mut p, &periodic([true, true], 4), 1.5);
    let n = p.n_owned;
    // Each ghost's total shift from its owned original, at build.
    let orig = by_id(&p, &p.pos);
    let shift: Vec<Vector<2>> = (n..p.len()).map(|g| p.pos[g] - orig[&p.id[g]]).collect();
    assert!(shift
        .iter()
        .all(|s| s.iter().all(|c| [0.0, 4.0, -4.0].contains(c))));
    // New owned values; stale ghosts.
    let mut x = p.pos.clone();
    let mut v = p.vel.clone();
    for i in 0..n {
        x[i] += Vector::<2>::new(0.125, -0.25);
        v[i] = Vector::<2>::new(-(i as f64), 2.0 * i as f64 + 0.5);
    }
    halo.forward_vectors(&comm, n, &mut x, true);
    halo.forward_vectors(&comm, n, &mut v, false);
    let (xo, vo) = (by_id(&p, &x), by_id(&p, &v));
    for g in n..p.len() {
        let id = p.id[g];
        assert_eq!(v[g], vo[&id], "velocity of ghost {g}");
        assert_eq!(x[g] - shift[g - n], xo[&id], "position of ghost {g}");
    }
}

#[test]
fn forward_by_and_forward_var_leave_images_to_the_caller_on_one_rank() {
    let comm = Comm::serial();
    let mut p = lattice::<2>(4);
    let halo = build(&mut p, &periodic([true, true], 4), 1.5);
    let n = p.n_owned;
    assert!(halo.ghosts() > 0);
    // No received ghosts on one rank: nothing is read or written.
    halo.forward_by(
        &comm,
        n,
        |_| -> f64 { panic!("get") },
        |g, _| panic!("put {g}"),
    );
    halo.forward_var(
        &comm,
        n,
        |_| panic!("count"),
        |_, _| panic!("get"),
        |g, _| panic!("put {g}"),
    );
    // The callers' pattern: forward_var, then each image takes its source's values.
    // A count made from a field that images share (here the id), so equal on both.
    let count = |j: usize| (p.id[j] % 3) as usize;
    let offs: Vec<usize> = (0..=p.len()).map(|j| (0..j).map(count).sum()).collect();
    let mut f = vec![f64::NAN; offs[p.len()]];
    let value = |id: u64, c: usize| id as f64 + c as f64 * 0.5;
    for i in 0..n {
        for c in 0..count(i) {
            f[offs[i] + c] = value(p.id[i], c);
        }
    }
    let get = |i: usize, buf: &mut Vec<f64>| buf.extend((0..count(i)).map(|c| value(p.id[i], c)));
    halo.forward_var(&comm, n, count, get, |g, _| panic!("put {g}"));
    assert!(
        f[offs[n]..].iter().all(|x| x.is_nan()),
        "images were touched"
    );
    for (g, src) in halo.image_pairs(n) {
        assert_eq!(count(g), count(src));
        f.copy_within(offs[src]..offs[src + 1], offs[g]);
    }
    for g in n..p.len() {
        let got = &f[offs[g]..offs[g + 1]];
        let want: Vec<f64> = (0..count(g)).map(|c| value(p.id[g], c)).collect();
        assert_eq!(got, &want[..], "ghost {g}");
    }
    assert!((n..p.len()).any(|g| count(g) > 1));
}

#[test]
fn migrate_on_one_rank_keeps_every_particle_and_drops_ghosts() {
    let comm = Comm::serial();
    let mut p = lattice::<2>(4);
    let before = p.clone();
    build(&mut p, &periodic([true, true], 4), 1.5);
    assert!(p.len() > p.n_owned);
    // One particle far outside the box: the single slab still holds it.
    p.pos[3] = Vector::<2>::new(2.0, 1e9);
    let m = migrate(&mut p, &Slabs::single(), &comm, 16, false).unwrap();
    assert_eq!((m.sent, m.rounds), (0, 0));
    assert_eq!(p.n_owned, 16);
    assert_eq!(p.len(), 16);
    assert_eq!(p.id, before.id);
    assert_eq!(p.kind, before.kind);
    assert_eq!(p.vel, before.vel);
    assert_eq!(p.partner, before.partner);
    assert_eq!(p.pos[3], Vector::<2>::new(2.0, 1e9));
    assert!((0..16)
        .filter(|&i| i != 3)
        .all(|i| p.pos[i] == before.pos[i]));
    // Every array was truncated, not only the positions.
    assert_eq!(
        [
            p.vel.len(),
            p.pressure.len(),
            p.fluid.len(),
            p.kind.len(),
            p.id.len(),
            p.partner.len()
        ],
        [16; 6]
    );
}

#[test]
fn wrap_puts_crossed_particles_back_inside() {
    let per = periodic([true, false], 4);
    let mut x = Vector::<2>::new(4.25, 5.0);
    per.wrap(&mut x);
    assert_eq!(
        x,
        Vector::<2>::new(0.25, 5.0),
        "non-periodic axis untouched"
    );
    let mut x = Vector::<2>::new(-0.25, -1.0);
    per.wrap(&mut x);
    assert_eq!(x, Vector::<2>::new(3.75, -1.0));
    // The half-open box: hi goes to lo, lo stays.
    let mut x = Vector::<2>::new(4.0, 0.0);
    per.wrap(&mut x);
    assert_eq!(x[0], 0.0);
    let mut x = Vector::<2>::new(0.0, 0.0);
    per.wrap(&mut x);
    assert_eq!(x[0], 0.0);
}

#[test]
fn ring_only_with_a_periodic_vertical_axis_on_several_ranks() {
    assert!(!periodic([false, true], 4).ring(1));
    assert!(periodic([false, true], 4).ring(2));
    assert!(!periodic([true, false], 4).ring(2));
    assert!(!Periodic::none(3).ring(4));
}

#[test]
fn wrap_then_migrate_then_build_keeps_ids_and_velocities() {
    let comm = Comm::serial();
    let per = periodic([true, true], 4);
    let mut p = lattice::<2>(4);
    build(&mut p, &per, 1.5);
    let n = p.n_owned;
    // A step that carries particles across each periodic face (less than a period).
    let step = |i: usize| Vector::<2>::new(if i.is_multiple_of(2) { 1.0 } else { -1.0 }, 0.75);
    for i in 0..n {
        p.pos[i] += step(i);
    }
    let (ids, vel) = (p.id[..n].to_vec(), p.vel[..n].to_vec());
    let moved: Vec<Vector<2>> = p.pos[..n].to_vec();
    for x in &mut p.pos[..n] {
        per.wrap(x);
    }
    migrate(&mut p, &Slabs::single(), &comm, n as u64, false).unwrap();
    assert_eq!(p.len(), n);
    assert_eq!(p.id, ids);
    assert_eq!(p.vel, vel);
    let mut crossed = 0;
    for (i, (x, m)) in p.pos.iter().zip(&moved).enumerate() {
        for (k, (&xk, &mk)) in x.iter().zip(m.iter()).enumerate() {
            assert!((0.0..4.0).contains(&xk), "particle {i} axis {k}");
            let d = xk - mk;
            assert!([0.0, 4.0, -4.0].contains(&d), "particle {i} moved by {d}");
            crossed += usize::from(d != 0.0);
        }
    }
    assert!(crossed > 0);
    // The new layer is that of the wrapped positions.
    let want = expected_images(&p, &per, |_| 1.5);
    let halo = build(&mut p, &per, 1.5);
    assert_eq!(ghost_set(&p), want);
    check_image_pairs(&p, &halo);
}
