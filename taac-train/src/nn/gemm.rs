//! The networks' matrix products, on the backend a run chose.
//!
//! Three backends: faer in f32 (every machine), and bf16 mixed precision on Intel AMX
//! tiles or, where a CPU has no tiles, on AVX-512 BF16 vectors ([`super::amx`]):
//! operands rounded to bf16, products summed in f32, results in f32. Weights, gradients and Adam's moments stay f32 in both (the master copy);
//! only the operands of a product are rounded, and only for that product.
//!
//! The backend is chosen once per process ([`select`]), since a run's products all run
//! on it, on both cores. Acting (rollout decisions and evaluation) runs inside
//! [`exact_f32`], so a run's greedy evaluation uses the f32 forward pass that its
//! exported file will run on the target, whatever the training backend.

use super::amx::{Amx, BLOCK, Bf16Vector, Unit, WideEpilogue};
use super::pack;
use crate::error::Error;
use faer::linalg::matmul::matmul;
use faer::reborrow::ReborrowMut as _;
use faer::{Accum, MatMut, MatRef, Par};
use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicU8, Ordering};

/// What a run asks for (`--set precision=...`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// f32 products (faer) everywhere.
    F32,
    /// bf16 products on AMX; an error where the machine has none.
    Bf16,
    /// bf16 where AMX is usable, f32 elsewhere.
    Auto,
}

impl Precision {
    /// Every precision, as named on the command line.
    pub const ALL: [(&'static str, Precision); 3] = [
        ("f32", Precision::F32),
        ("bf16", Precision::Bf16),
        ("auto", Precision::Auto),
    ];

    /// The precision called `name`.
    ///
    /// # Errors
    /// A message listing the known names.
    pub fn parse(name: &str) -> Result<Self, Error> {
        crate::config::named(&Self::ALL, "precision", name)
    }

    /// Its command-line name.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, p)| *p == self)
            .map_or("?", |(n, _)| n)
    }
}

/// Where the products run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// faer, f32.
    F32,
    /// AMX tiles, bf16 operands and f32 sums.
    AmxBf16,
    /// AVX-512 BF16 vectors (`vdpbf16ps`), bf16 operands and f32 sums: where the CPU
    /// has no tiles.
    VectorBf16,
}

impl Backend {
    /// The backend `precision` gets on this machine.
    ///
    /// `bf16` is AMX's tiles where the CPU and kernel allow them, else AVX-512 BF16's
    /// vectors; `auto` is AMX's tiles or f32. The vectors are not chosen by `auto`:
    /// their update is at most about 1.2x f32's here (`taac-train bench`), too little to give up
    /// by default a trainer that computes exactly what its exported f32 file will.
    ///
    /// # Errors
    /// `bf16` on a machine with neither.
    pub fn resolve(precision: Precision) -> Result<Self, Error> {
        let amx = Amx::get().is_some();
        match precision {
            Precision::F32 => Ok(Backend::F32),
            Precision::Auto if amx => Ok(Backend::AmxBf16),
            Precision::Auto => Ok(Backend::F32),
            Precision::Bf16 if amx => Ok(Backend::AmxBf16),
            Precision::Bf16 if Bf16Vector::get().is_some() => Ok(Backend::VectorBf16),
            Precision::Bf16 => Err(Error::Unsupported(
                "precision=bf16 needs AMX-BF16 (a CPU with AMX tiles and a Linux kernel that \
                 grants them) or AVX-512 BF16; this machine has neither: use precision=f32 \
                 or auto"
                    .into(),
            )),
        }
    }

    /// Its name in `config.json`, `summary.json` and the bench.
    pub fn name(self) -> &'static str {
        match self {
            Backend::F32 => "f32-faer",
            Backend::AmxBf16 => "bf16-amx",
            Backend::VectorBf16 => "bf16-avx512",
        }
    }
}

/// The process's backend: 0 f32, 1 AMX, 2 AVX-512 BF16.
static SELECTED: AtomicU8 = AtomicU8::new(0);

thread_local! {
    /// Depth of [`exact_f32`] calls on this thread.
    static EXACT: Cell<u32> = const { Cell::new(0) };
    /// Packing buffers, reused by every product on this thread.
    static PACKED: RefCell<(Vec<u16>, Vec<u16>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// Makes `backend` the one every later product of this process runs on (outside
/// [`exact_f32`]).
pub fn select(backend: Backend) {
    let code = match backend {
        Backend::F32 => 0,
        Backend::AmxBf16 => 1,
        Backend::VectorBf16 => 2,
    };
    SELECTED.store(code, Ordering::Relaxed);
}

/// The backend selected for this process.
pub fn selected() -> Backend {
    match SELECTED.load(Ordering::Relaxed) {
        1 => Backend::AmxBf16,
        2 => Backend::VectorBf16,
        _ => Backend::F32,
    }
}

/// The bf16 unit of `backend`, if it has one and this machine has it.
pub fn unit_of(backend: Backend) -> Option<Unit> {
    match backend {
        Backend::F32 => None,
        Backend::AmxBf16 => Amx::get().map(Unit::Tiles),
        Backend::VectorBf16 => Bf16Vector::get().map(Unit::Vectors),
    }
}

/// Runs `f` with every product on this thread in f32, whatever the process's backend.
pub fn exact_f32<R>(f: impl FnOnce() -> R) -> R {
    struct Leave;
    impl Drop for Leave {
        fn drop(&mut self) {
            EXACT.with(|d| d.set(d.get() - 1));
        }
    }
    EXACT.with(|d| d.set(d.get() + 1));
    let _leave = Leave;
    f()
}

/// Smallest `m`, `n` and `k` worth a trip through a bf16 unit: below it the padding to
/// whole blocks costs more than faer's f32 product (the networks' input layers and
/// output heads stay on faer).
pub const BF16_MIN_DIM: usize = 16;

/// What a product does to each value on its way into `c`: fused into the AMX path's
/// copy out of the tiles, so that the output is written once (with f32 products, a pass
/// after the product). Both give the same values as the separate pass would.
#[derive(Clone, Copy, Debug)]
pub enum Epilogue<'a> {
    /// `c = a b`.
    None,
    /// `c = a b + bias` (one bias per column), through a ReLU when `relu`.
    Bias {
        /// One per column of `c`.
        bias: &'a [f32],
        /// Whether `max(0, .)` follows.
        relu: bool,
    },
    /// `c = a b` where `gate > 0`, else 0: the gradient through a ReLU whose output was
    /// `gate` (the shape of `c`).
    Gate(MatRef<'a, f32>),
}

impl<'a> Epilogue<'a> {
    /// The epilogue of the rows of `c` from `row0` on (a product's lower half).
    pub fn rows(self, row0: usize) -> Self {
        match self {
            Epilogue::Gate(gate) => Epilogue::Gate(gate.subrows(row0, gate.nrows() - row0)),
            other => other,
        }
    }

    /// The epilogue of the columns of `c` from `col0` on (a product's right half).
    pub fn cols(self, col0: usize) -> Self {
        match self {
            Epilogue::None => Epilogue::None,
            Epilogue::Bias { bias, relu } => Epilogue::Bias {
                bias: &bias[col0..],
                relu,
            },
            Epilogue::Gate(gate) => Epilogue::Gate(gate.subcols(col0, gate.ncols() - col0)),
        }
    }

    /// Applies `self` to `values`, rows `row0..` of column `col` of `c`, in place
    /// (always inlined, so that it vectorises at the width of the function it is in).
    #[inline(always)]
    pub fn apply(&self, values: &mut [f32], row0: usize, col: usize) {
        match *self {
            Epilogue::None => {}
            Epilogue::Bias { bias, relu: true } => {
                let b = bias[col];
                values.iter_mut().for_each(|v| *v = (*v + b).max(0.0));
            }
            Epilogue::Bias { bias, relu: false } => {
                let b = bias[col];
                values.iter_mut().for_each(|v| *v += b);
            }
            Epilogue::Gate(gate) => {
                let gate = gate.col(col).subrows(row0, values.len());
                match gate.try_as_col_major() {
                    Some(g) => {
                        for (v, &g) in values.iter_mut().zip(g.as_slice()) {
                            // a select rather than a branch, so that the loop vectorises
                            *v = if g <= 0.0 { 0.0 } else { *v };
                        }
                    }
                    None => {
                        for (i, v) in values.iter_mut().enumerate() {
                            *v = if gate[i] <= 0.0 { 0.0 } else { *v };
                        }
                    }
                }
            }
        }
    }
}

/// `epilogue` applied to every column of `c` (column-major), after an f32 product.
/// Inlined into [`WideEpilogue::epilogue_pass`] too: both give the same values bit for bit
/// (each value gets one add, max or select, whatever the vector width).
///
/// # Panics
/// If `c`'s columns are not contiguous.
#[inline(always)]
pub fn epilogue_pass(mut c: MatMut<'_, f32>, epilogue: &Epilogue<'_>) {
    for j in 0..c.ncols() {
        epilogue.apply(super::linear::column_mut(c.rb_mut(), j), 0, j);
    }
}

/// `c = a b` (`Accum::Replace`) or `c += a b` (`Accum::Add`), on this thread's backend.
pub fn product(c: MatMut<'_, f32>, accum: Accum, a: MatRef<'_, f32>, b: MatRef<'_, f32>) {
    product_with(c, accum, a, b, Epilogue::None);
}

/// [`product`], each value passed through `epilogue` (which needs `Accum::Replace`).
///
/// # Panics
/// If an epilogue is asked for with `Accum::Add`.
pub fn product_with(
    mut c: MatMut<'_, f32>,
    accum: Accum,
    a: MatRef<'_, f32>,
    b: MatRef<'_, f32>,
    epilogue: Epilogue<'_>,
) {
    assert!(
        matches!(epilogue, Epilogue::None) || matches!(accum, Accum::Replace),
        "an epilogue follows a product that replaces c"
    );
    let large = a.nrows().min(a.ncols()).min(b.ncols()) >= BF16_MIN_DIM;
    let unit = (large && EXACT.with(Cell::get) == 0)
        .then(|| unit_of(selected()))
        .flatten();
    match unit {
        Some(unit) => bf16_product(unit, c, accum, a, b, epilogue),
        None => {
            matmul(c.rb_mut(), accum, a, b, 1.0, Par::Seq);
            if !matches!(epilogue, Epilogue::None) {
                // at AVX-512 or AVX2 width where the CPU has it (this crate is
                // compiled for SSE, and the pass was a tenth of an f32 TAAC update)
                match WideEpilogue::get() {
                    Some(wide) => wide.epilogue_pass(c, &epilogue),
                    None => epilogue_pass(c, &epilogue),
                }
            }
        }
    }
}

/// `c (+)= a b` on a bf16 unit, computed as `c^T = b^T a^T`: the networks' matrices
/// are column-major, so `b^T`'s rows and `a^T`'s pairs of rows are contiguous, and each
/// accumulator tile's rows are columns of `c`.
pub fn bf16_product(
    unit: Unit,
    c: MatMut<'_, f32>,
    accum: Accum,
    a: MatRef<'_, f32>,
    b: MatRef<'_, f32>,
    epilogue: Epilogue<'_>,
) {
    let (m, n, k) = (a.nrows(), b.ncols(), a.ncols());
    assert_eq!(b.nrows(), k, "inner dimensions differ");
    assert_eq!((c.nrows(), c.ncols()), (m, n), "output has the wrong shape");
    let halves = m * n * k >= SPLIT_MACS;
    // the buffers are taken out of the thread's cell, not borrowed from it: a thread
    // waiting in a join may run another product (stolen work), which then packs into
    // buffers of its own
    let (mut ta, mut tb) = PACKED.with(|p| std::mem::take(&mut *p.borrow_mut()));
    {
        let (ta, tb) = (&mut ta, &mut tb);
        if halves {
            rayon::join(
                || unit.vector().pack_rows(b.transpose(), ta),
                || unit.vector().pack_vnni(a.transpose(), tb),
            );
        } else {
            unit.vector().pack_rows(b.transpose(), ta);
            unit.vector().pack_vnni(a.transpose(), tb);
        }
        let kblocks = pack::kblocks(k);
        let span = 2 * kblocks * BLOCK; // one pair of blocks
        let (row_pairs, col_pairs) = (pack::block_pairs(n), pack::block_pairs(m));
        if halves && col_pairs >= 2 {
            // rows of c (TB's column pairs) in two halves
            let left = col_pairs.div_ceil(2);
            let (top, bottom) = c.split_at_row_mut(32 * left);
            let (tb_top, tb_bottom) = tb.split_at(left * span);
            rayon::join(
                || unit.product(ta, tb_top, kblocks, top, accum, epilogue.rows(0)),
                || {
                    unit.product(
                        ta,
                        tb_bottom,
                        kblocks,
                        bottom,
                        accum,
                        epilogue.rows(32 * left),
                    )
                },
            );
        } else if halves && row_pairs >= 2 {
            // columns of c (TA's row pairs) in two halves
            let left = row_pairs.div_ceil(2);
            let (first, second) = c.split_at_col_mut(32 * left);
            let (ta_first, ta_second) = ta.split_at(left * span);
            rayon::join(
                || unit.product(ta_first, tb, kblocks, first, accum, epilogue.cols(0)),
                || {
                    unit.product(
                        ta_second,
                        tb,
                        kblocks,
                        second,
                        accum,
                        epilogue.cols(32 * left),
                    )
                },
            );
        } else {
            unit.product(ta, tb, kblocks, c, accum, epilogue);
        }
    }
    PACKED.with(|p| *p.borrow_mut() = (ta, tb));
}

/// Multiply-adds from which a product is packed and multiplied in two halves at once,
/// on the process's two worker threads ([`crate::learner::pair`]): each element of `c`
/// is computed as it would be whole, so the result is the same bit for bit. Below this,
/// the hand-off costs more than it saves. Inside the halves of an update that already
/// run at once (the critic replicas), the second half simply runs on the same core.
pub const SPLIT_MACS: usize = 1 << 22;
