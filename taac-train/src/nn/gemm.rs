//! The networks' matrix products, on the backend a run chose.
//!
//! Two backends: faer in f32 (every machine), and bf16 mixed precision on Intel AMX
//! tiles ([`super::amx`]): operands rounded to bf16, products summed in f32, results
//! in f32. Weights, gradients and Adam's moments stay f32 in both (the master copy);
//! only the operands of a product are rounded, and only for that product.
//!
//! The backend is chosen once per process ([`select`]), since a run's products all run
//! on it, on both cores. Acting (rollout decisions and evaluation) runs inside
//! [`exact_f32`], so a run's greedy evaluation uses the f32 forward pass that its
//! exported file will run on the target, whatever the training backend.

use super::amx::{Amx, BLOCK};
use super::pack;
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicU8, Ordering};

/// What a run asks for (`--set precision=...`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, p)| *p)
            .ok_or_else(|| format!("unknown precision '{name}' (known: f32, bf16, auto)"))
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
}

impl Backend {
    /// The backend `precision` gets on this machine.
    ///
    /// # Errors
    /// `bf16` on a machine whose CPU or kernel does not allow AMX.
    pub fn resolve(precision: Precision) -> Result<Self, String> {
        let amx = Amx::get().is_some();
        match precision {
            Precision::F32 => Ok(Backend::F32),
            Precision::Auto if amx => Ok(Backend::AmxBf16),
            Precision::Auto => Ok(Backend::F32),
            Precision::Bf16 if amx => Ok(Backend::AmxBf16),
            Precision::Bf16 => Err(
                "precision=bf16 needs AMX-BF16 (a CPU with AMX tiles and a Linux kernel that \
                 grants them); this machine has none: use precision=f32 or auto"
                    .into(),
            ),
        }
    }

    /// Its name in `config.json`, `summary.json` and the bench.
    pub fn name(self) -> &'static str {
        match self {
            Backend::F32 => "f32-faer",
            Backend::AmxBf16 => "bf16-amx",
        }
    }
}

/// The process's backend: 0 f32, 1 AMX.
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
    SELECTED.store(u8::from(backend == Backend::AmxBf16), Ordering::Relaxed);
}

/// The backend selected for this process.
pub fn selected() -> Backend {
    if SELECTED.load(Ordering::Relaxed) == 1 {
        Backend::AmxBf16
    } else {
        Backend::F32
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

/// Smallest `m`, `n` and `k` worth a trip through the tiles: below it the padding to
/// whole tiles costs more than faer's f32 product (the networks' input layers and
/// output heads stay on faer).
pub const AMX_MIN_DIM: usize = 16;

/// `c = a b` (`Accum::Replace`) or `c += a b` (`Accum::Add`), on this thread's backend.
pub fn product(c: MatMut<'_, f32>, accum: Accum, a: MatRef<'_, f32>, b: MatRef<'_, f32>) {
    let large = a.nrows().min(a.ncols()).min(b.ncols()) >= AMX_MIN_DIM;
    let amx = (selected() == Backend::AmxBf16 && large && EXACT.with(Cell::get) == 0)
        .then(Amx::get)
        .flatten();
    match amx {
        Some(amx) => amx_product(amx, c, accum, a, b),
        None => matmul(c, accum, a, b, 1.0, Par::Seq),
    }
}

/// `c (+)= a b` on the tiles, computed as `c^T = b^T a^T`: the networks' matrices are
/// column-major, so `b^T`'s rows and `a^T`'s pairs of rows are contiguous, and each
/// accumulator tile's rows are columns of `c`.
pub fn amx_product(
    amx: Amx,
    c: MatMut<'_, f32>,
    accum: Accum,
    a: MatRef<'_, f32>,
    b: MatRef<'_, f32>,
) {
    let (m, n, k) = (a.nrows(), b.ncols(), a.ncols());
    assert_eq!(b.nrows(), k, "inner dimensions differ");
    assert_eq!((c.nrows(), c.ncols()), (m, n), "output has the wrong shape");
    let halves = m * n * k >= SPLIT_MACS;
    PACKED.with(|packed| {
        let (ta, tb) = &mut *packed.borrow_mut();
        if halves {
            rayon::join(
                || amx.pack_rows(b.transpose(), ta),
                || amx.pack_vnni(a.transpose(), tb),
            );
        } else {
            amx.pack_rows(b.transpose(), ta);
            amx.pack_vnni(a.transpose(), tb);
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
                || amx.product(ta, tb_top, kblocks, top, accum),
                || amx.product(ta, tb_bottom, kblocks, bottom, accum),
            );
        } else if halves && row_pairs >= 2 {
            // columns of c (TA's row pairs) in two halves
            let left = row_pairs.div_ceil(2);
            let (first, second) = c.split_at_col_mut(32 * left);
            let (ta_first, ta_second) = ta.split_at(left * span);
            rayon::join(
                || amx.product(ta_first, tb, kblocks, first, accum),
                || amx.product(ta_second, tb, kblocks, second, accum),
            );
        } else {
            amx.product(ta, tb, kblocks, c, accum);
        }
    });
}

/// Multiply-adds from which a product is packed and multiplied in two halves at once,
/// on the process's two worker threads ([`crate::learner::pair`]): each element of `c`
/// is computed as it would be whole, so the result is the same bit for bit. Below this,
/// the hand-off costs more than it saves. Inside the halves of an update that already
/// run at once (the critic replicas), the second half simply runs on the same core.
pub const SPLIT_MACS: usize = 1 << 22;
