//! Results on disk: the output directory (never silently overwritten), `case.toml`,
//! HDF5 snapshots with an XDMF index that ParaView opens, and `stats.csv`.
//!
//! On several ranks, rank 0 writes the text files and the index; every snapshot is one
//! HDF5 file written by all ranks through parallel HDF5 (MPI-IO): file and dataset creation
//! are collective, and each rank writes its own contiguous block of rows in a collective
//! transfer (`seam`).

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::comm::Comm;
use crate::error::OutputError;

mod seam;

/// Files this program writes into an output directory; `--force` removes exactly these.
const OWN_FILES: [&str; 4] = ["case.toml", "stats.csv", "snapshots.xdmf", "summary.toml"];

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |cause| OutputError::Io {
        path: path.display().to_string(),
        cause,
    }
}

fn h5_err(path: &Path) -> impl Fn(hdf5::Error) -> OutputError + '_ {
    move |e| OutputError::Hdf5 {
        path: path.display().to_string(),
        msg: e.to_string(),
    }
}

/// Checks and creates the output directory. An existing non-empty directory is refused
/// unless `force`, which removes the results of an earlier run (and only those).
pub fn prepare_dir(dir: &Path, force: bool) -> Result<(), OutputError> {
    let not_writable = |cause| OutputError::NotWritable {
        dir: dir.display().to_string(),
        cause,
    };
    if dir.exists() {
        let mut entries = fs::read_dir(dir).map_err(not_writable)?;
        if entries.next().is_some() {
            if !force {
                return Err(OutputError::NotEmpty {
                    dir: dir.display().to_string(),
                });
            }
            for f in OWN_FILES {
                let p = dir.join(f);
                if p.exists() {
                    fs::remove_file(&p).map_err(io_err(&p))?;
                }
            }
            let snaps = dir.join("snapshots");
            if snaps.exists() {
                fs::remove_dir_all(&snaps).map_err(io_err(&snaps))?;
            }
        }
    }
    fs::create_dir_all(dir.join("snapshots")).map_err(not_writable)?;
    let probe = dir.join(".write_probe");
    fs::write(&probe, b"").map_err(not_writable)?;
    fs::remove_file(&probe).map_err(not_writable)?;
    Ok(())
}

/// One rank's block of a snapshot: rows [offset, offset + id.len()) of `total`, ordered by
/// particle id.
pub struct SnapshotData {
    pub dim: usize,
    pub total: usize,
    pub offset: usize,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub pressure: Vec<f64>,
    pub fluid: Vec<i32>,
    pub kind: Vec<u8>,
    pub id: Vec<u64>,
}

/// What a checkpoint holds beyond a snapshot (checkpoint.rs): this rank's rows of the
/// positions at which the neighbour list in use was built, and, from rank 0, the run's
/// counters and the case as run.
pub struct CheckpointExtra<'a> {
    pub search_position: &'a [f64],
    /// Scalar attributes (time and step are written as in a snapshot).
    pub attrs_f64: Vec<(String, f64)>,
    pub attrs_u64: Vec<(&'static str, u64)>,
    /// Rank 0's full arrays, empty on the other ranks.
    pub area0: &'a [u64],
    pub case_toml: &'a [u8],
    /// Lengths of the root arrays (the same on every rank).
    pub area0_len: usize,
    pub case_len: usize,
}

struct SnapRecord {
    time: f64,
    file: String,
    n: usize,
}

pub struct Output {
    dir: PathBuf,
    dim: usize,
    /// Rank 0 writes the text files and the index.
    root: bool,
    snaps: Vec<SnapRecord>,
    /// Snapshots of the earlier legs of a run resumed in place, listed in the index first.
    earlier: Vec<SnapRecord>,
    /// Index of the first snapshot of this run (a restart continues the numbering).
    first_index: usize,
    stats: Option<BufWriter<fs::File>>,
    pub bytes_written: u64,
}

/// Checkpoints kept in `checkpoints/`: the newest two (a run killed while writing one
/// leaves the one before, complete, under its final name).
const CHECKPOINTS_KEPT: usize = 2;

impl Output {
    pub fn new(dir: &Path, dim: usize, root: bool) -> Output {
        Output {
            dir: dir.to_path_buf(),
            dim,
            root,
            snaps: Vec::new(),
            earlier: Vec::new(),
            first_index: 0,
            stats: None,
            bytes_written: 0,
        }
    }

    /// Numbers this run's snapshots from `index` on (a restart).
    pub fn set_first_index(&mut self, index: usize) {
        self.first_index = index;
    }

    /// Writes the HDF5 file `tmp` collectively, then (rank 0) renames it to `fin`. Every rank
    /// has closed the file, and every rank's rows are in, before it is renamed; otherwise all
    /// ranks report the first failure and the temporary file stays.
    fn write_h5_renamed(
        &mut self,
        comm: &Comm,
        [tmp, fin]: [&Path; 2],
        step: u64,
        time: f64,
        s: &SnapshotData,
        extra: Option<&CheckpointExtra>,
    ) -> Result<(), OutputError> {
        let result = write_h5(comm, tmp, step, time, s, extra);
        comm.barrier();
        if let Some((rank, msg)) = comm.first_failure(result.err().map(|e| e.to_string())) {
            return Err(OutputError::Hdf5 {
                path: tmp.display().to_string(),
                msg: if comm.size() > 1 {
                    format!("on rank {rank}: {msg}")
                } else {
                    msg
                },
            });
        }
        if self.root {
            fs::rename(tmp, fin).map_err(io_err(fin))?;
            self.bytes_written += fs::metadata(fin).map(|m| m.len()).unwrap_or(0);
        }
        Ok(())
    }

    /// Writes `checkpoints/ckpt_<step>.h5` through a temporary name, then removes all but
    /// the newest `CHECKPOINTS_KEPT` checkpoints. Collective.
    pub fn write_checkpoint(
        &mut self,
        comm: &Comm,
        step: u64,
        time: f64,
        s: &SnapshotData,
        extra: &CheckpointExtra,
    ) -> Result<PathBuf, OutputError> {
        let dir = self.dir.join("checkpoints");
        if self.root {
            fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        }
        comm.barrier();
        let name = format!("ckpt_{step:012}.h5");
        let fin = dir.join(&name);
        let tmp = dir.join(format!("{name}.tmp"));
        self.write_h5_renamed(comm, [&tmp, &fin], step, time, s, Some(extra))?;
        if self.root {
            let mut old: Vec<PathBuf> = fs::read_dir(&dir)
                .map_err(io_err(&dir))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("ckpt_") && n.ends_with(".h5"))
                })
                .collect();
            old.sort();
            let n = old.len().saturating_sub(CHECKPOINTS_KEPT);
            for p in &old[..n] {
                fs::remove_file(p).map_err(io_err(p))?;
            }
        }
        Ok(fin)
    }

    /// Writes a text file (rank 0 only; a no-op elsewhere).
    pub fn write_text(&mut self, name: &str, text: &str) -> Result<(), OutputError> {
        if !self.root {
            return Ok(());
        }
        let p = self.dir.join(name);
        fs::write(&p, text).map_err(io_err(&p))?;
        self.bytes_written += text.len() as u64;
        Ok(())
    }

    /// Writes `snapshots/snap_<index>.h5` (through a temporary name, so an interrupted
    /// write never leaves a truncated snapshot under the final name) and rewrites the XDMF
    /// index. Collective: every rank passes its block.
    pub fn write_snapshot(
        &mut self,
        comm: &Comm,
        index: usize,
        step: u64,
        time: f64,
        s: &SnapshotData,
    ) -> Result<(), OutputError> {
        let name = format!("snap_{index:06}.h5");
        let fin = self.dir.join("snapshots").join(&name);
        let tmp = self.dir.join("snapshots").join(format!("{name}.tmp"));
        self.write_h5_renamed(comm, [&tmp, &fin], step, time, s, None)?;
        self.snaps.push(SnapRecord {
            time,
            file: format!("snapshots/{name}"),
            n: s.total,
        });
        if self.root {
            self.write_xdmf()?;
        }
        Ok(())
    }

    fn write_xdmf(&mut self) -> Result<(), OutputError> {
        let d = self.dim;
        let geo = if d == 2 { "XY" } else { "XYZ" };
        let mut x = String::new();
        x.push_str("<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n");
        x.push_str("<Xdmf Version=\"3.0\">\n <Domain>\n");
        x.push_str(
            "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
        );
        for s in self.earlier.iter().chain(&self.snaps) {
            let n = s.n;
            let item = |field: &str, dims: &str, ty: &str, prec: usize| {
                format!(
                    "<DataItem Dimensions=\"{dims}\" NumberType=\"{ty}\" Precision=\"{prec}\" Format=\"HDF\">{}:/{field}</DataItem>",
                    s.file
                )
            };
            x.push_str(&format!(
                "   <Grid Name=\"{}\" GridType=\"Uniform\">\n    <Time Value=\"{:.9e}\"/>\n",
                s.file, s.time
            ));
            x.push_str(&format!(
                "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\"/>\n"
            ));
            x.push_str(&format!(
                "    <Geometry GeometryType=\"{geo}\">{}</Geometry>\n",
                item("position", &format!("{n} {d}"), "Float", 8)
            ));
            let attrs: [(&str, &str, String, &str, usize); 5] = [
                ("velocity", "Vector", format!("{n} {d}"), "Float", 8),
                ("pressure", "Scalar", format!("{n}"), "Float", 8),
                ("fluid", "Scalar", format!("{n}"), "Int", 4),
                ("kind", "Scalar", format!("{n}"), "UChar", 1),
                ("id", "Scalar", format!("{n}"), "UInt", 8),
            ];
            for (name, at, dims, ty, prec) in attrs {
                x.push_str(&format!(
                    "    <Attribute Name=\"{name}\" AttributeType=\"{at}\" Center=\"Node\">{}</Attribute>\n",
                    item(name, &dims, ty, prec)
                ));
            }
            x.push_str("   </Grid>\n");
        }
        x.push_str("  </Grid>\n </Domain>\n</Xdmf>\n");
        let fin = self.dir.join("snapshots.xdmf");
        let tmp = self.dir.join("snapshots.xdmf.tmp");
        fs::write(&tmp, x).map_err(io_err(&tmp))?;
        fs::rename(&tmp, &fin).map_err(io_err(&fin))?;
        Ok(())
    }

    /// Takes over the output of an earlier run in this directory for `--resume`, from its
    /// checkpoint at `step` with `next_index` snapshots written before it: `stats.csv` keeps
    /// its header and the rows up to `step` and is appended to; the snapshots numbered
    /// `next_index` on (written after the checkpoint, by a run that was then stopped) are
    /// removed, the earlier ones stay in the XDMF index. Nothing is changed when the
    /// directory's statistics do not belong to this case or lack rows up to the checkpoint.
    /// Collective (rank 0 does the work; the others only learn the numbering).
    pub fn continue_in_place(
        &mut self,
        header: &[String],
        step: u64,
        next_index: usize,
    ) -> Result<(), OutputError> {
        self.first_index = next_index;
        if !self.root {
            return Ok(());
        }
        let refuse = |msg: String| OutputError::Resume {
            dir: self.dir.display().to_string(),
            msg,
        };
        let p = self.dir.join("stats.csv");
        let text = fs::read_to_string(&p).map_err(io_err(&p))?;
        let mut lines = text.lines();
        let head = header.join(",");
        if lines.next() != Some(head.as_str()) {
            return Err(refuse(
                "its stats.csv has other columns than this case makes: resume with the case the run was made with".into(),
            ));
        }
        let mut kept = format!("{head}\n");
        let mut last = None;
        for line in lines {
            let s = line.split(',').next().and_then(|s| s.parse::<u64>().ok());
            match s {
                Some(s) if s <= step => {
                    kept.push_str(line);
                    kept.push('\n');
                    last = Some(s);
                }
                // Rows after the checkpoint, and a row cut short by the stop, go.
                _ => {}
            }
        }
        if last != Some(step) {
            return Err(refuse(format!(
                "its stats.csv ends at step {} before the checkpoint's step {step}: continue with --restart into another --out",
                last.map_or("none".to_string(), |s| s.to_string())
            )));
        }
        // The snapshots: read those to keep before anything is removed.
        let sdir = self.dir.join("snapshots");
        let mut earlier = Vec::new();
        let mut stale = Vec::new();
        for e in fs::read_dir(&sdir).map_err(io_err(&sdir))? {
            let path = e.map_err(io_err(&sdir))?.path();
            let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            let Some(rest) = name.strip_prefix("snap_") else {
                continue;
            };
            let (digits, tmp) = match (rest.strip_suffix(".h5"), rest.strip_suffix(".h5.tmp")) {
                (Some(d), _) => (d, false),
                (_, Some(d)) => (d, true),
                _ => continue,
            };
            let Ok(index) = digits.parse::<usize>() else {
                continue;
            };
            if tmp || index >= next_index {
                stale.push(path);
                continue;
            }
            let unreadable = |e: hdf5::Error| {
                refuse(format!(
                    "its snapshot {} cannot be read ({e}); move it away to resume without it",
                    path.display()
                ))
            };
            let f = hdf5::File::open(&path).map_err(unreadable)?;
            let time = f
                .attr("time")
                .and_then(|a| a.read_scalar::<f64>())
                .map_err(unreadable)?;
            let n = f
                .dataset("id")
                .map(|d| d.shape().first().copied().unwrap_or(0))
                .map_err(unreadable)?;
            earlier.push((
                index,
                SnapRecord {
                    time,
                    file: format!("snapshots/{name}"),
                    n,
                },
            ));
        }
        earlier.sort_by_key(|(i, _)| *i);
        self.earlier = earlier.into_iter().map(|(_, r)| r).collect();
        let tmp = self.dir.join("stats.csv.tmp");
        fs::write(&tmp, kept).map_err(io_err(&tmp))?;
        fs::rename(&tmp, &p).map_err(io_err(&p))?;
        for path in stale {
            fs::remove_file(&path).map_err(io_err(&path))?;
        }
        let f = fs::OpenOptions::new()
            .append(true)
            .open(&p)
            .map_err(io_err(&p))?;
        self.stats = Some(BufWriter::new(f));
        self.write_xdmf()
    }

    /// Appends one row to `stats.csv`, writing the header first (rank 0 only).
    pub fn stats_row(&mut self, header: &[String], row: &[String]) -> Result<(), OutputError> {
        if !self.root {
            return Ok(());
        }
        let p = self.dir.join("stats.csv");
        if self.stats.is_none() {
            let f = fs::File::create(&p).map_err(io_err(&p))?;
            let mut w = BufWriter::new(f);
            writeln!(w, "{}", header.join(",")).map_err(io_err(&p))?;
            self.stats = Some(w);
        }
        if let Some(w) = self.stats.as_mut() {
            writeln!(w, "{}", row.join(",")).map_err(io_err(&p))?;
        }
        Ok(())
    }

    pub fn flush(&mut self) -> Result<(), OutputError> {
        let p = self.dir.join("stats.csv");
        if let Some(w) = self.stats.as_mut() {
            w.flush().map_err(io_err(&p))?;
        }
        Ok(())
    }

    /// The index the next snapshot gets.
    pub fn snapshot_count(&self) -> usize {
        self.first_index + self.snaps.len()
    }

    /// Snapshots written by this run.
    pub fn snapshots_written(&self) -> usize {
        self.snaps.len()
    }
}

/// Creates the snapshot file (collectively on several ranks) and writes this rank's rows.
/// The collective calls (file, datasets, attributes, close) are made in the same order on
/// every rank; a failure of this rank's own writes is kept until they are done.
fn write_h5(
    comm: &Comm,
    path: &Path,
    step: u64,
    time: f64,
    s: &SnapshotData,
    extra: Option<&CheckpointExtra>,
) -> Result<(), OutputError> {
    let e = h5_err(path);
    let f = match comm.raw() {
        Some(raw) if comm.size() > 1 => hdf5::File::with_options()
            .with_fapl(|p| p.mpio(raw, None))
            .create(path)
            .map_err(&e)?,
        _ => hdf5::File::create(path).map_err(&e)?,
    };
    let wide = wide_arrays(path, s, extra)?;
    let mut rows = Rows {
        f: &f,
        total: s.total,
        lo: s.offset,
        collective: comm.size() > 1 && comm.raw().is_some(),
        own: Ok(()),
    };
    for (name, v) in wide {
        rows.wide(name, v).map_err(&e)?;
    }
    let at = (s.total, s.offset);
    rows.column("pressure", at, &s.pressure, seam::Type::F64)
        .map_err(&e)?;
    rows.column("fluid", at, &s.fluid, seam::Type::I32)
        .map_err(&e)?;
    rows.column("kind", at, &s.kind, seam::Type::U8)
        .map_err(&e)?;
    rows.column("id", at, &s.id, seam::Type::U64).map_err(&e)?;
    if let Some(x) = extra {
        rows.checkpoint_extra(x, comm.rank() == 0).map_err(&e)?;
    }
    scalar_attr(&f, "time", &time).map_err(&e)?;
    scalar_attr(&f, "step", &step).map_err(&e)?;
    let Rows { own, .. } = rows;
    // Every dataset and attribute handle is dropped by now, as a parallel close requires.
    f.close().map_err(&e)?;
    own.map_err(&e)
}

/// The (n, d) arrays of this rank's rows, by dataset name: positions and velocities, and a
/// checkpoint's search positions. An error where an array's length is not its rows'.
fn wide_arrays<'a>(
    path: &Path,
    s: &'a SnapshotData,
    extra: Option<&CheckpointExtra<'a>>,
) -> Result<Vec<(&'static str, ndarray::ArrayView2<'a, f64>)>, OutputError> {
    let shape_err = |x: ndarray::ShapeError| OutputError::Hdf5 {
        path: path.display().to_string(),
        msg: x.to_string(),
    };
    let (n, d) = (s.id.len(), s.dim);
    if [s.position.len(), s.velocity.len()] != [n * d, n * d]
        || [s.pressure.len(), s.fluid.len(), s.kind.len()] != [n, n, n]
    {
        return Err(OutputError::Hdf5 {
            path: path.display().to_string(),
            msg: "snapshot arrays of different lengths".into(),
        });
    }
    let pos = ndarray::ArrayView2::from_shape((n, d), &s.position).map_err(shape_err)?;
    let vel = ndarray::ArrayView2::from_shape((n, d), &s.velocity).map_err(shape_err)?;
    let search = match extra {
        Some(x) => {
            if x.search_position.len() != n * d {
                return Err(OutputError::Hdf5 {
                    path: path.display().to_string(),
                    msg: "checkpoint arrays of different lengths".into(),
                });
            }
            Some(ndarray::ArrayView2::from_shape((n, d), x.search_position).map_err(shape_err)?)
        }
        None => None,
    };
    let mut wide = vec![("position", pos), ("velocity", vel)];
    if let Some(v) = search {
        wide.push(("search_position", v));
    }
    Ok(wide)
}

/// A scalar attribute of the file.
fn scalar_attr<T: hdf5::H5Type>(f: &hdf5::File, name: &str, v: &T) -> hdf5::Result<()> {
    f.new_attr::<T>()
        .create(name)
        .and_then(|a| a.write_scalar(v))
}

/// The datasets of one snapshot file: `total` rows, this rank's from row `lo`, written
/// collectively (`seam`) or, on one rank, with hdf5's own writes; `own` keeps the first
/// failure of this rank's writes until every collective call is made.
struct Rows<'a> {
    f: &'a hdf5::File,
    total: usize,
    lo: usize,
    collective: bool,
    own: hdf5::Result<()>,
}

impl Rows<'_> {
    /// Keeps the first failure of this rank's own writes.
    fn keep(&mut self, r: hdf5::Result<()>) {
        self.own = std::mem::replace(&mut self.own, Ok(())).and(r);
    }

    /// A (total, d) dataset of f64 with this rank's (n, d) rows `v`.
    fn wide(&mut self, name: &str, v: ndarray::ArrayView2<f64>) -> hdf5::Result<()> {
        let (n, d) = v.dim();
        let ds = self
            .f
            .new_dataset::<f64>()
            .shape((self.total, d))
            .create(name)?;
        if self.collective {
            let r = seam::write_rows(&ds, self.lo, n, d, v.as_ptr().cast(), seam::Type::F64);
            self.keep(r);
        } else if n > 0 {
            let r = ds.write_slice(v, (self.lo..self.lo + n, ..));
            self.keep(r);
        }
        Ok(())
    }

    /// A 1D dataset of `total` values with this rank's `v` from row `lo`.
    fn column<T: hdf5::H5Type>(
        &mut self,
        name: &str,
        (total, lo): (usize, usize),
        v: &[T],
        ty: seam::Type,
    ) -> hdf5::Result<()> {
        let ds = self.f.new_dataset::<T>().shape(total).create(name)?;
        if self.collective {
            let r = seam::write_rows(&ds, lo, v.len(), 1, v.as_ptr().cast(), ty);
            self.keep(r);
        } else if !v.is_empty() {
            let r = ds.write_slice(v, lo..lo + v.len());
            self.keep(r);
        }
        Ok(())
    }

    /// A checkpoint's blocks beyond a snapshot: rank 0's (`root`) arrays of areas and of the
    /// case, and the run's counters as attributes.
    fn checkpoint_extra(&mut self, x: &CheckpointExtra, root: bool) -> hdf5::Result<()> {
        let blocks: [(&str, usize, bool); 2] = [
            ("area0", x.area0_len, true),
            ("case_toml", x.case_len, false),
        ];
        for (name, len, is_area) in blocks {
            let at = (len, 0);
            if is_area {
                let v: &[u64] = if root { x.area0 } else { &[] };
                self.column(name, at, v, seam::Type::U64)?;
            } else {
                let v: &[u8] = if root { x.case_toml } else { &[] };
                self.column(name, at, v, seam::Type::U8)?;
            }
        }
        for (name, v) in &x.attrs_f64 {
            scalar_attr(self.f, name, v)?;
        }
        for (name, v) in &x.attrs_u64 {
            scalar_attr(self.f, name, v)?;
        }
        Ok(())
    }
}
