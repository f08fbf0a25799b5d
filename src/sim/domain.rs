//! The domain and its halo: z-slabs, ghosts, periodic images, migration, the neighbour list.

use crate::config::Face;
use crate::decomp::Slabs;
use crate::halo::{Halo, Periodic};
use crate::neighbor::NeighborList;
use crate::Vector;

/// Where the particles live: this rank's slab, its ghost layer and periodic images, and
/// the neighbour list over owned and ghost particles.
pub(crate) struct Domain<const D: usize> {
    /// Local index (owned or ghost) of each owned dummy's wall partner, else u32::MAX.
    pub(crate) partner_local: Vec<u32>,
    pub(crate) slabs: Slabs,
    pub(crate) halo: Halo,
    pub(crate) periodic: Periodic,
    /// Global particle count (fixed).
    pub(crate) total: u64,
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
    pub(crate) faces: Vec<Face>,
    /// Copy the owned positions at this step's neighbour search (a checkpoint follows).
    pub(crate) keep_search: bool,
    pub(crate) search_copy: Vec<Vector<D>>,
}
