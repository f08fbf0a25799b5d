//! Snapshots gathered by id, checkpoints written and restored on any number of ranks.

use super::{agree, Resume, Simulation};

use crate::checkpoint::Checkpoint;
use crate::comm::{Comm, Reduce};
use crate::error::SimError;
use crate::output::{CheckpointExtra, Output, SnapshotData};
use crate::particles::Particles;
use crate::Vector;

/// This rank's share of a checkpoint's rows (rows lo.. hold ids lo..; `chunk` rows a rank).
struct RowShare {
    /// The first id of each rank's share (u64::MAX for an empty share, which come last):
    /// ids are ascending over the shares, with gaps where gas was vented.
    firsts: Vec<u64>,
    rows: crate::checkpoint::Rows,
}

impl RowShare {
    /// The rank whose share would hold `id`.
    fn owner(&self, id: u64) -> usize {
        self.firsts.partition_point(|&f| f <= id).saturating_sub(1)
    }

    /// The row of `id` in this rank's share.
    fn row(&self, id: u64) -> Option<usize> {
        self.rows.id.binary_search(&id).ok()
    }
}

impl<const D: usize> Simulation<D> {
    /// This rank's block of the snapshot: particles are sent to rank floor(id ranks / N), so
    /// rank r holds the contiguous ids [ceil(r N / ranks), ceil((r + 1) N / ranks)), ordered
    /// by id. Collective.
    pub fn snapshot(&self, comm: &Comm) -> SnapshotData {
        self.gather(comm, None).0
    }

    /// This rank's block of the id-ordered global arrays (see `snapshot`), with the rows of
    /// `extra` (one vector per owned particle) routed alongside. Collective.
    pub(super) fn gather(
        &self,
        comm: &Comm,
        extra: Option<&[Vector<D>]>,
    ) -> (SnapshotData, Vec<f64>) {
        let p = &self.state.p;
        let size = comm.size() as u64;
        let n_total = self.domain.id_bound;
        let dest = |id: u64| ((id as u128 * size as u128) / n_total.max(1) as u128) as usize;
        let rec = Particles::<D>::RECORD;
        let w = rec + if extra.is_some() { D } else { 0 };
        // Each stage's buffers are freed once the next holds their content: at the peak
        // about two copies of the block are held, not four (docs/scaling.md).
        let recv = {
            let mut order: Vec<usize> = (0..p.n_owned).collect();
            order.sort_unstable_by_key(|&i| p.id[i]);
            let mut counts = vec![0usize; comm.size()];
            let mut send = Vec::with_capacity(order.len() * w);
            // Ids sorted ascending means destinations ascending: records already grouped.
            for &i in &order {
                counts[dest(p.id[i])] += w;
                p.pack(i, &mut send);
                if let Some(e) = extra {
                    send.extend(e[i].iter().map(|x| x.to_bits()));
                }
            }
            drop(order);
            comm.all_to_all_v(&send, &counts)
        };
        let mut block = Particles::<D>::default();
        let mut block_extra: Vec<f64> = Vec::new();
        for r in recv.chunks_exact(w) {
            block.unpack_all(&r[..rec]);
            block_extra.extend(r[rec..].iter().map(|&b| f64::from_bits(b)));
        }
        drop(recv);
        let mut order: Vec<usize> = (0..block.len()).collect();
        order.sort_unstable_by_key(|&i| block.id[i]);
        // Rank r's block starts after the particles of the ranks below: ceil(r N / ranks)
        // when every id is present once, and still a consistent layout if not (a
        // diagnostic snapshot after a failed count check).
        let offset = comm.exclusive_prefix_u64(block.len() as u64) as usize;
        let total = comm.sum_u64(block.len() as u64) as usize;
        let mut s = SnapshotData {
            dim: D,
            total,
            offset,
            position: Vec::with_capacity(order.len() * D),
            velocity: Vec::with_capacity(order.len() * D),
            pressure: Vec::with_capacity(order.len()),
            fluid: Vec::with_capacity(order.len()),
            kind: Vec::with_capacity(order.len()),
            id: Vec::with_capacity(order.len()),
        };
        let mut ex = Vec::with_capacity(if extra.is_some() { order.len() * D } else { 0 });
        for &i in &order {
            s.position.extend(block.pos[i].iter());
            s.velocity.extend(block.vel[i].iter());
            s.pressure.push(block.pressure[i]);
            s.fluid.push(block.fluid[i]);
            s.kind.push(block.kind[i] as u8);
            s.id.push(block.id[i]);
            if extra.is_some() {
                ex.extend_from_slice(&block_extra[i * D..(i + 1) * D]);
            }
        }
        (s, ex)
    }

    /// Writes a checkpoint of the state after this step (the search positions were kept
    /// by `keep_search`). Collective.
    pub(super) fn write_checkpoint(
        &self,
        out: &mut Output,
        comm: &Comm,
        next_output: f64,
        next_checkpoint: f64,
    ) -> Result<(), SimError> {
        if self.domain.search_copy.len() != self.state.p.n_owned {
            return Err(SimError::Internal(
                "a checkpoint without the search positions of its step".into(),
            ));
        }
        // The statistics up to this step are on disk before the checkpoint is: a run
        // resumed in place from it (`--resume`) finds every row it keeps.
        let r = out.flush().map_err(SimError::from);
        agree(comm, r)?;
        let (data, search) = self.gather(comm, Some(&self.domain.search_copy));
        let case = if comm.is_root() {
            self.case.to_toml()?.into_bytes()
        } else {
            Vec::new()
        };
        let case_len = comm.max(case.len() as f64) as usize;
        let area0: &[u64] = if comm.is_root() {
            &self.diag.area0
        } else {
            &[]
        };
        let acc = comm.max_n(self.pressure.accel_max);
        let extra = CheckpointExtra {
            search_position: &search,
            attrs_f64: [
                ("next_output", next_output),
                ("next_checkpoint", next_checkpoint),
                ("acceleration_max", acc[0].max(acc[1])),
                ("acceleration_max_gas", acc[1]),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .chain(
                self.models
                    .films
                    .iter()
                    .enumerate()
                    .map(|(k, f)| (format!("film_formed_{k}"), f.formed.unwrap_or(f64::NAN))),
            )
            .collect(),
            attrs_u64: vec![("snapshots", out.snapshot_count() as u64)],
            area0,
            case_toml: &case,
            area0_len: self.diag.area0.len(),
            case_len,
        };
        let r = out
            .write_checkpoint(comm, self.clock.step, self.clock.time, &data, &extra)
            .map(|_| ())
            .map_err(SimError::from);
        agree(comm, r)
    }

    /// Replaces the state of a freshly built simulation by that of a checkpoint: positions,
    /// velocities and pressures by particle id, the neighbour list and ghosts rebuilt at
    /// the positions of the checkpoint's last search (so that the next step is the one the
    /// uninterrupted run takes), time, step, A0 and the output schedule. Any number of
    /// ranks. Collective.
    pub fn restore(&mut self, ck: &Checkpoint, comm: &Comm) -> Result<(), SimError> {
        let fail = |msg: String| ck.error(msg);
        // Fewer particles than the case makes: gas vented before the checkpoint (each
        // missing particle is then checked to be gas, `restore_pass`).
        let vents = self.state.surface_rule.vent;
        let n = ck.total as u64;
        if ck.dim != D || n > self.domain.total || (n < self.domain.total && !vents) {
            let why = if ck.dim == D && n < self.domain.total {
                " (fewer, and no gas of this case meets an open face to have left)"
            } else {
                ""
            };
            return Err(fail(format!(
                "it holds {} particles in {}D, this case makes {} in {D}D{why}: restart with the case the checkpoint was written from",
                ck.total, ck.dim, self.domain.total,
            )));
        }
        if ck.area0.len() != self.diag.area0.len() {
            return Err(fail(format!(
                "it has {} fluid pairs, this case {}: restart with the case the checkpoint was written from",
                ck.area0.len(),
                self.diag.area0.len()
            )));
        }
        if ck.time.is_nan() || ck.time >= self.case.time.end {
            return Err(fail(format!(
                "it is at t = {} s, not before time.end = {} s: raise time.end (--set time.end=...)",
                ck.time, self.case.time.end
            )));
        }
        if let Some(max) = self.case.time.max_steps.filter(|&m| ck.step >= m) {
            return Err(fail(format!(
                "it is at step {}, not before time.max_steps = {max}: raise time.max_steps (--set time.max_steps=...)",
                ck.step
            )));
        }
        // This rank's share of the rows, read once; the passes fetch rows from the shares.
        let (lo, hi, _) = crate::checkpoint::share_of(comm.rank(), comm.size(), ck.total);
        let rows = agree(comm, ck.read_rows(lo, hi))?;
        let firsts = comm.all_gather_u64(rows.id.first().copied().unwrap_or(u64::MAX));
        let share = RowShare { firsts, rows };
        // Pass 1: the state at the last search; the vented gas leaves.
        self.state.surface.iter_mut().for_each(|s| *s = false);
        let r = self.restore_pass(ck, &share, comm, true);
        agree(comm, r)?;
        let gone = self.domain.total - n;
        self.domain.total = n;
        let mine = if gone > 0 {
            let keep = self.state.remove_gas(&self.state.surface.clone());
            keep.iter().filter(|&&k| !k).count() as u64
        } else {
            0
        };
        if comm.sum_u64(mine) != gone {
            return Err(fail(format!(
                "{gone} particles are missing from it, not all of them vented gas: restart with the case the checkpoint was written from"
            )));
        }
        self.domain.exchange(comm, &mut self.state.p)?;
        self.relayout(comm)?;
        if comm.size() > 1 && self.rebalance_now(comm)? {
            self.domain.exchange(comm, &mut self.state.p)?;
            self.relayout(comm)?;
        }
        self.state.wall_density(comm, &self.domain);
        // Pass 2: the positions after the last correction; the ghosts follow.
        let r = self.restore_pass(ck, &share, comm, false);
        agree(comm, r)?;
        let n_owned = self.state.p.n_owned;
        self.domain
            .halo
            .forward_vectors(comm, n_owned, &mut self.state.p.pos, true);
        self.domain
            .halo
            .forward_vectors(comm, n_owned, &mut self.state.p.vel, false);
        self.clock.time = ck.time;
        self.clock.step = ck.step;
        self.diag.area0 = ck.area0.clone();
        // `acceleration_max` is the largest of both; `acceleration_max_gas`, absent from a
        // checkpoint of an older build, the gas's (equal to it where the gas set it).
        self.pressure.accel_max = match ck.acceleration_max_gas {
            Some(g) if g == ck.acceleration_max => [0.0, g],
            Some(g) => [ck.acceleration_max, g],
            None => [ck.acceleration_max, 0.0],
        };
        if ck.film_formed.len() != self.models.films.len() {
            return Err(fail(format!(
                "it has {} films, this case {}: restart with the case the checkpoint was written from",
                ck.film_formed.len(),
                self.models.films.len()
            )));
        }
        for (f, &t) in self.models.films.iter_mut().zip(&ck.film_formed) {
            f.formed = t.is_finite().then_some(t);
        }
        self.clock.resume = Some(Resume {
            next_output: ck.next_output,
            next_checkpoint: ck.next_checkpoint,
            snapshots: ck.snapshots as usize,
        });
        Ok(())
    }

    /// Sets the owned particles from the checkpoint rows of their ids: on the first pass
    /// position = search position, velocity and pressure; on the second the position. Each
    /// rank asks the rank whose share holds an id for its row (two all-to-all exchanges).
    /// Collective; the error comes after the exchanges.
    fn restore_pass(
        &mut self,
        ck: &Checkpoint,
        share: &RowShare,
        comm: &Comm,
        first: bool,
    ) -> Result<(), SimError> {
        let n_owned = self.state.p.n_owned;
        let size = comm.size();
        // Requests, grouped by the rank whose share holds the id.
        let dest = |id: u64| share.owner(id).min(size - 1);
        let mut order: Vec<usize> = (0..n_owned).collect();
        order.sort_by_key(|&i| dest(self.state.p.id[i]));
        let mut counts = vec![0usize; size];
        for &i in &order {
            counts[dest(self.state.p.id[i])] += 1;
        }
        let ids: Vec<u64> = order.iter().map(|&i| self.state.p.id[i]).collect();
        let (asked, asked_counts) = comm.all_to_all_v_counted(&ids, &counts);
        // Replies: a found flag, then the fields of the pass.
        let width = if first { 2 * D + 4 } else { D + 1 };
        let rows = &share.rows;
        let mut reply = Vec::with_capacity(asked.len() * width);
        for &id in &asked {
            let Some(k) = share.row(id) else {
                reply.extend(std::iter::repeat_n(0.0, width));
                continue;
            };
            reply.push(1.0);
            if first {
                reply.extend_from_slice(&rows.search_position[k * D..(k + 1) * D]);
                reply.extend_from_slice(&rows.velocity[k * D..(k + 1) * D]);
                reply.push(rows.pressure[k]);
                reply.push(rows.fluid[k] as f64);
                reply.push(rows.kind[k] as f64);
            } else {
                reply.extend_from_slice(&rows.position[k * D..(k + 1) * D]);
            }
        }
        let reply_counts: Vec<usize> = asked_counts.iter().map(|&c| c * width).collect();
        let got = comm.all_to_all_v(&reply, &reply_counts);
        let mut missing = 0usize;
        let mut mismatch: Option<u64> = None;
        let p = &mut self.state.p;
        for (n, &i) in order.iter().enumerate() {
            let r = &got[n * width..(n + 1) * width];
            if r[0] != 1.0 {
                missing += 1;
                if first {
                    // Left through an open face before the checkpoint, if gas (checked by
                    // `restore`).
                    self.state.surface[i] = true;
                }
                continue;
            }
            if first {
                for a in 0..D {
                    p.pos[i][a] = r[1 + a];
                    p.vel[i][a] = r[1 + D + a];
                }
                p.pressure[i] = r[1 + 2 * D];
                if r[2 + 2 * D] != p.fluid[i] as f64 || r[3 + 2 * D] != p.kind[i] as u8 as f64 {
                    mismatch.get_or_insert(p.id[i]);
                }
            } else {
                for a in 0..D {
                    p.pos[i][a] = r[1 + a];
                }
            }
        }
        let fail = |msg: String| ck.error(msg);
        if let Some(id) = mismatch {
            return Err(fail(format!(
                "particle id {id} has another fluid or kind in this case: restart with the case the checkpoint was written from"
            )));
        }
        if missing > 0 && !(first && self.domain.total > ck.total as u64) {
            return Err(fail(format!(
                "{missing} of this rank's {n_owned} particles are not in it"
            )));
        }
        Ok(())
    }
}
