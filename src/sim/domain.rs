//! The domain and its halo: z-slabs, ghosts, periodic images, migration, the neighbour list.

use super::{agree, Clock, State, REORDER_INTERVAL};
use crate::comm::{Comm, Reduce};
use crate::config::{axis_names, Face, ParallelCfg};
use crate::decomp::{Slabs, DUMMY_LOAD};
use crate::error::SimError;
use crate::halo::{migrate, Halo, Periodic};
use crate::neighbor::{build_list, CellGrid, NeighborList};
use crate::particles::{Kind, Particles, NO_PARTNER};
use crate::pressure::step::StepDomain;
use crate::timers::{Phase, Timers};
use crate::Vector;

/// Where the particles live: this rank's slab, its ghost layer and periodic images, and
/// the neighbour list over owned and ghost particles.
pub(crate) struct Domain<const D: usize> {
    /// Local index (owned or ghost) of each owned dummy's wall partner, else u32::MAX.
    pub(crate) partner_local: Vec<u32>,
    pub(crate) slabs: Slabs,
    pub(crate) halo: Halo,
    pub(crate) periodic: Periodic,
    /// Global particle count: the scene's, less the gas that has left through an open face
    /// (`SurfaceRule::vent`).
    pub(crate) total: u64,
    /// One past the largest global id: the scene's particle count (ids of gas that has
    /// left are not reused).
    pub(crate) id_bound: u64,
    /// Halo depth of wall particles (deep enough for every dummy to see its partner) and
    /// of all others (r_e).
    pub(crate) depth_wall: f64,
    pub(crate) depth: f64,
    pub(crate) rebalances: u64,
    pub(crate) ghost_sum: u64,
    /// Every face is walled or periodic: without void inside, the PPE has no Dirichlet row
    /// and fixes the pressure only up to a constant.
    pub(crate) closed_domain: bool,
    pub(crate) list: NeighborList,
    /// The cells of the last search (kept for their memory).
    pub(crate) grid: CellGrid<D>,
    pub(crate) faces: Vec<Face>,
    /// Copy the owned positions at this step's neighbour search (a checkpoint follows).
    pub(crate) keep_search: bool,
    /// The search gives dry walls no row (the free surface is judged by the walls' fluid
    /// side; see `search`).
    pub(crate) skip_dry_walls: bool,
    pub(crate) search_copy: Vec<Vector<D>>,
}

impl<const D: usize> Domain<D> {
    /// What the pressure step reads of the domain.
    pub(crate) fn step_view(&self) -> StepDomain<'_> {
        StepDomain {
            halo: &self.halo,
            list: &self.list,
            periodic: &self.periodic,
            total: self.id_bound,
        }
    }

    /// Phase 1, refresh: the ghosts take the positions and velocities of the last
    /// correction. Collective.
    pub(crate) fn refresh(&self, comm: &Comm, p: &mut Particles<D>, timers: &mut Timers) {
        let n_owned = p.n_owned;
        timers.time(Phase::Halo, || {
            self.halo.forward_vectors(comm, n_owned, &mut p.pos, true);
            self.halo.forward_vectors(comm, n_owned, &mut p.vel, false);
        });
    }

    /// Phase 4, migrate: periodic wrap and domain check of the predicted positions, then
    /// the particles that left this rank's slab move to their new owner (after re-cutting
    /// the slabs when the load is out of balance). Collective.
    pub(crate) fn migrate(
        &mut self,
        comm: &Comm,
        parallel: &ParallelCfg,
        clock: &Clock,
        state: &mut State<D>,
        timers: &mut Timers,
    ) -> Result<(), SimError> {
        timers.time(Phase::Migration, || -> Result<(), SimError> {
            // Gas beyond an open face leaves; the work of those that stay, from the
            // neighbour list of the old order, for a re-cut at this step.
            let mut work = None;
            if state.surface_rule.vent {
                let out = self.outside(&state.p);
                let keep = state.remove_gas(&out);
                let gone = keep.iter().filter(|&&k| !k).count() as u64;
                if gone > 0 {
                    let kept = (0..keep.len()).filter(|&i| keep[i]);
                    work = Some(kept.map(|i| self.work(i)).collect::<Vec<f64>>());
                }
                self.total -= comm.sum_u64(gone);
            }
            let n_owned = state.p.n_owned;
            for x in &mut state.p.pos[..n_owned] {
                self.periodic.wrap(x);
            }
            let r = self.check(&state.p, state.re, clock);
            agree(comm, r)?;
            if comm.size() > 1 && (clock.step + 1).is_multiple_of(parallel.rebalance_interval) {
                let th = parallel.rebalance_threshold;
                self.rebalance(comm, &state.p, th, false, work.as_deref())?;
            }
            self.exchange(comm, &mut state.p)
        })
    }

    /// Phase 5, ghosts and neighbours: every REORDER_INTERVAL steps the owned particles are
    /// sorted by cell; then the new ghost layer and the neighbour search at the predicted
    /// positions (kept for a checkpoint when one follows this step). Collective.
    pub(crate) fn ghosts_and_neighbours(
        &mut self,
        comm: &Comm,
        clock: &Clock,
        state: &mut State<D>,
        timers: &mut Timers,
    ) -> Result<(), SimError> {
        if clock.step.is_multiple_of(REORDER_INTERVAL) {
            timers.time(Phase::Search, || state.reorder());
        }
        timers.time(Phase::Halo, || -> Result<(), SimError> {
            let r = self.layout(comm, state);
            agree(comm, r)
        })?;
        timers.time(Phase::Search, || self.search(&state.p, state.re));
        if self.keep_search {
            let n_owned = state.p.n_owned;
            self.search_copy.clear();
            self.search_copy.extend_from_slice(&state.p.pos[..n_owned]);
        }
        Ok(())
    }

    /// Moves the particles that left this rank's slab to their owners. Collective.
    pub(crate) fn exchange(&self, comm: &Comm, p: &mut Particles<D>) -> Result<(), SimError> {
        let ring = self.periodic.ring(comm.size());
        migrate(p, &self.slabs, comm, self.total, ring)?;
        Ok(())
    }

    /// Builds the ghost layer over the owned particles, sizes every per-particle field of
    /// the state for owned + ghost particles and finds each owned dummy's wall partner.
    /// Collective.
    pub(crate) fn layout(&mut self, comm: &Comm, state: &mut State<D>) -> Result<(), SimError> {
        let (dw, d) = (self.depth_wall, self.depth);
        let depth = |k| if k == Kind::Wall { dw } else { d };
        self.halo
            .build(&mut state.p, &self.slabs, &self.periodic, comm, depth);
        self.ghost_sum += self.halo.ghosts() as u64;
        state.fit_fields();
        self.find_partners(comm, &state.p)
    }

    /// Each owned dummy's partner, among the local (owned or ghost) walls; of several
    /// copies (periodic images share the id), the nearest.
    fn find_partners(&mut self, comm: &Comm, p: &Particles<D>) -> Result<(), SimError> {
        let n = p.len();
        let mut walls: std::collections::HashMap<u64, Vec<u32>> = Default::default();
        for i in (0..n).filter(|&i| p.kind[i] == Kind::Wall) {
            walls.entry(p.id[i]).or_default().push(i as u32);
        }
        self.partner_local.clear();
        for i in 0..p.n_owned {
            let w = p.partner[i];
            let x = p.pos[i];
            let pos = &p.pos;
            self.partner_local.push(if w == NO_PARTNER {
                u32::MAX
            } else {
                let nearest = walls.get(&w).and_then(|c| {
                    c.iter().copied().min_by(|&a, &b| {
                        let da = (pos[a as usize] - x).norm_squared();
                        let db = (pos[b as usize] - x).norm_squared();
                        da.total_cmp(&db)
                    })
                });
                match nearest {
                    Some(j) => j,
                    None => {
                        return Err(SimError::Internal(format!(
                            "the wall partner (id {w}) of dummy particle id {} is not in the halo of rank {}",
                            p.id[i],
                            comm.rank()
                        )))
                    }
                }
            });
        }
        Ok(())
    }

    /// The neighbour list of the owned particles over owned and ghost ones.
    pub(crate) fn search(&mut self, p: &Particles<D>, re: f64) {
        self.grid.rebuild(&p.pos, &p.id, re);
        let grid = &self.grid;
        // Dummy particles need no neighbours of their own: they only serve as neighbours.
        // Nor does a dry wall particle where the free surface is judged by the walls' fluid
        // side: with no fluid particle in its neighbour cells (none within r_e) it is
        // free-surface (p = 0): its fluid count, zero, is below `surface_beta` (> 0, checked
        // by the case) times the part of N0 that its walls and dummies leave, which is not
        // empty next to the dry inside of the domain. No kernel reads anything else from
        // its row: its number density enters no PPE row, its divergence is zero and its
        // smoothed density is its own. So it gets an empty row, the same run bit for bit
        // (checked on the dam breaks and tanks), and the dry walls of a dam break cost no
        // search.
        let (pos, kind) = (&p.pos, &p.kind);
        let wet = self
            .skip_dry_walls
            .then(|| grid.cells_with(|j| kind[j] == Kind::Fluid));
        build_list(pos, p.n_owned, re, grid, &mut self.list, |i| {
            match (kind[i], &wet) {
                (Kind::Dummy, _) => false,
                (Kind::Wall, Some(wet)) => grid.near_flagged(&pos[i], wet),
                _ => true,
            }
        });
    }

    /// The work of owned particle i for the balance: its neighbour count (the search, the
    /// number density, its PPE row and its gradient all walk that list) plus DUMMY_LOAD, so
    /// that a dummy (no list of its own) counts little. Needs the list of the owned set.
    fn work(&self, i: usize) -> f64 {
        DUMMY_LOAD + self.list.of(i).len() as f64
    }

    /// This rank's load for balancing.
    pub(crate) fn load(&self, n_owned: usize) -> f64 {
        (0..n_owned).map(|i| self.work(i)).sum()
    }

    /// Owned particle i's work: `work[i]` where given (the owned particles were compacted
    /// since the last search), else from the neighbour list.
    fn work_of(&self, work: Option<&[f64]>, i: usize) -> f64 {
        work.map_or_else(|| self.work(i), |w| w[i])
    }

    /// Re-cuts the slabs when the load imbalance max/mean exceeds the threshold; the next
    /// migration moves the particles. Collective.
    /// With `always`, re-cuts whatever the imbalance. Returns whether the cuts moved.
    /// `work`: each owned particle's work where the owned particles no longer match the
    /// neighbour list (gas removed at this migration).
    pub(crate) fn rebalance(
        &mut self,
        comm: &Comm,
        p: &Particles<D>,
        threshold: f64,
        always: bool,
        work: Option<&[f64]>,
    ) -> Result<bool, SimError> {
        let n = p.n_owned;
        let load: f64 = (0..n).map(|i| self.work_of(work, i)).sum();
        let [max] = comm.max_n([load]);
        let mean = comm.sum(load) / comm.size() as f64;
        if mean <= 0.0 || (!always && max / mean <= threshold) {
            return Ok(false);
        }
        let zs: Vec<f64> = p.pos[..n].iter().map(|x| x[D - 1]).collect();
        // Cuts that would make a slab thinner than the halo (the load piled into a few
        // slabs) are not taken: the old ones stay, and the imbalance with them. The outcome
        // is the same on every rank (it comes from the global histogram).
        match Slabs::balanced(comm, &zs, |i| self.work_of(work, i), self.depth_wall) {
            Ok(slabs) => {
                self.slabs = slabs;
                self.rebalances += 1;
                Ok(true)
            }
            Err(SimError::SlabTooThin { .. }) => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// Which owned particles lie beyond an open face (not walled, not periodic).
    fn outside(&self, p: &Particles<D>) -> Vec<bool> {
        let (lo, hi) = (&self.periodic.lo, &self.periodic.hi);
        let open: Vec<(usize, bool)> = (0..D)
            .filter(|&k| !self.periodic.axes[k])
            .flat_map(|k| [(k, false), (k, true)])
            .filter(|&(axis, high)| !self.faces.contains(&Face { axis, high }))
            .collect();
        p.pos[..p.n_owned]
            .iter()
            .map(|x| {
                open.iter()
                    .any(|&(k, high)| if high { x[k] > hi[k] } else { x[k] < lo[k] })
            })
            .collect()
    }

    /// Fluid particles may not leave through an open face nor pass behind the wall layers
    /// (deeper than `re`).
    fn check(&self, p: &Particles<D>, re: f64, clock: &Clock) -> Result<(), SimError> {
        let (lo, hi) = (&self.periodic.lo, &self.periodic.hi);
        for i in (0..p.n_owned).filter(|&i| p.kind[i] == Kind::Fluid) {
            let x = p.pos[i];
            if !x.iter().all(|v| v.is_finite()) {
                return Err(SimError::NonFinite {
                    field: "position",
                    step: clock.step + 1,
                    time: clock.time,
                    id: p.id[i],
                });
            }
            for k in (0..D).filter(|&k| !self.periodic.axes[k]) {
                for high in [false, true] {
                    let out = if high { x[k] - hi[k] } else { lo[k] - x[k] };
                    let walled = self.faces.contains(&Face { axis: k, high });
                    if out > if walled { re } else { 0.0 } {
                        return Err(left_domain(p.id[i], &x, k, high, walled, clock));
                    }
                }
            }
        }
        Ok(())
    }
}

/// The error of a fluid particle found beyond face (k, high).
fn left_domain<const D: usize>(
    id: u64,
    x: &Vector<D>,
    k: usize,
    high: bool,
    walled: bool,
    clock: &Clock,
) -> SimError {
    let face = format!("{}{}", if high { "+" } else { "-" }, axis_names(D)[k]);
    SimError::LeftDomain {
        id,
        face: if walled {
            format!("the wall on face {face}")
        } else {
            format!("the open face {face}")
        },
        hint: if walled {
            "A particle passing a wall means the step is too large or the \
             collision model is off: reduce time.cfl or time.dt_max, or set \
             collision.enabled = true"
        } else {
            "Enlarge the domain or put a wall on that face (walls.faces)"
        },
        step: clock.step + 1,
        time: clock.time,
        position: (0..D).map(|a| x[a]).collect(),
    }
}
