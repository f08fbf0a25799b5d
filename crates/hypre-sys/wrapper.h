#include "HYPRE.h"
#include "HYPRE_IJ_mv.h"
#include "HYPRE_parcsr_ls.h"
/* The ParCSR internals, to hand a matrix over without the IJ interface's per-entry
   search (src/pressure/boomeramg.rs, `ParCsr`). */
#include "_hypre_parcsr_mv.h"
