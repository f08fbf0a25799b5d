//! The thin HDF5 seam: a collective (MPI-IO) write of a block of rows, which hdf5-metno's
//! high-level API does not offer (its writes are independent). Every rank calls it for every
//! dataset, in the same order, with its own block (possibly empty).

use hdf5_sys::h5d::{H5Dget_space, H5Dwrite};
use hdf5_sys::h5p::H5P_CLS_DATASET_XFER;
use hdf5_sys::h5p::{H5FD_mpio_xfer_t, H5Pclose, H5Pcreate, H5Pset_dxpl_mpio};
use hdf5_sys::h5s::{
    H5S_seloper_t, H5Sclose, H5Screate_simple, H5Sselect_hyperslab, H5Sselect_none,
};
use hdf5_sys::h5t::{H5T_NATIVE_DOUBLE, H5T_NATIVE_INT32, H5T_NATIVE_UCHAR, H5T_NATIVE_UINT64};

/// Memory type of the buffer.
#[derive(Clone, Copy)]
pub enum Type {
    F64,
    I32,
    U8,
    U64,
}

/// Writes `n` rows of `width` values from `buf` at row `lo` of the 1D (width 1) or 2D
/// dataset `ds`, as a collective transfer.
pub fn write_rows(
    ds: &hdf5::Dataset,
    lo: usize,
    n: usize,
    width: usize,
    buf: *const std::ffi::c_void,
    ty: Type,
) -> hdf5::Result<()> {
    let rank = if width == 1 { 1 } else { 2 };
    let start = [lo as u64, 0];
    let count = [n as u64, width as u64];
    let empty = [0u64; 1];
    // SAFETY: plain HDF5 C calls on identifiers created here (closed before return) and
    // on the open dataset `ds`; `buf` points to n * width values of type `ty` (checked
    // by the caller), read only when n > 0.
    let status = unsafe {
        let mem_type = match ty {
            Type::F64 => *H5T_NATIVE_DOUBLE,
            Type::I32 => *H5T_NATIVE_INT32,
            Type::U8 => *H5T_NATIVE_UCHAR,
            Type::U64 => *H5T_NATIVE_UINT64,
        };
        let fspace = H5Dget_space(ds.id());
        let mspace = if n > 0 {
            H5Sselect_hyperslab(
                fspace,
                H5S_seloper_t::H5S_SELECT_SET,
                start.as_ptr(),
                std::ptr::null(),
                count.as_ptr(),
                std::ptr::null(),
            );
            H5Screate_simple(rank, count.as_ptr(), std::ptr::null())
        } else {
            H5Sselect_none(fspace);
            let m = H5Screate_simple(1, empty.as_ptr(), std::ptr::null());
            H5Sselect_none(m);
            m
        };
        let dxpl = H5Pcreate(*H5P_CLS_DATASET_XFER);
        H5Pset_dxpl_mpio(dxpl, H5FD_mpio_xfer_t::H5FD_MPIO_COLLECTIVE);
        let status = H5Dwrite(ds.id(), mem_type, mspace, fspace, dxpl, buf);
        H5Pclose(dxpl);
        H5Sclose(mspace);
        H5Sclose(fspace);
        status
    };
    if status < 0 {
        return Err(hdf5::Error::from("collective H5Dwrite failed"));
    }
    Ok(())
}
