//! The bf16 matrix units, Intel AMX tiles and AVX-512 BF16 vectors: the one place in
//! the trainer with `unsafe` code.
//!
//! AMX needs three things no safe Rust API gives on stable: the CPUID bits (AMX-TILE
//! and AMX-BF16), the Linux permission to use the tile data state
//! (`arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`: without it the first tile
//! instruction kills the process), and the instructions themselves, which stable Rust
//! reaches only through `asm!` (the AMX intrinsics are nightly-only). [`Amx::get`]
//! checks the first two once per process and hands out a token; only the token runs
//! [`Unit::product`] on the tiles, so no tile instruction executes on a machine that
//! lacks them.
//!
//! [`Bf16Vector::pack_rows`] and [`Bf16Vector::pack_vnni`] round and lay out the
//! operands 32 values at a time with AVX-512 BF16 (`vcvtne2ps2bf16`, ties to even), for
//! the two storage orders the networks hand them, and leave any other to
//! [`super::pack`]'s safe code, which defines the layouts and is the reference the
//! tests hold them to.
//!
//! [`Unit::product`] multiplies operands so packed:
//! `D = TA * TB` with `TA` in row blocks of 16 rows x 32 bf16 and `TB` in the VNNI
//! layout (pairs of `k` interleaved), both zero-padded to whole blocks. Each step of
//! its inner loop keeps a 32 x 32 block of `D` in four f32 accumulator tiles, loads two
//! tiles of each operand and issues four `tdpbf16ps` (each 16 x 16 x 32 multiply-adds,
//! bf16 x bf16 products summed in f32). The tiles live only inside one `asm!` block.
//!
//! Where the CPU has AVX-512 BF16 but no tiles (AMD Zen 4 and 5, some Intel server
//! parts), [`Unit::product`] multiplies the same packed operands with
//! `vdpbf16ps` (each lane adds a pair of bf16 products to an f32): eight rows of a 32 x
//! 32 block at a time, in sixteen accumulator registers. Measured here (AMD EPYC), the
//! instruction does twice the multiply-adds of an f32 `vfmadd` per cycle.
//!
//! [`WideEpilogue`] runs the f32 products' epilogue pass (bias, ReLU, ReLU gradient) at
//! AVX-512 or AVX2 width: the crate is compiled for the x86-64 baseline (SSE), and that
//! pass is a tenth of an f32 update.

#![allow(unsafe_code)]

use super::gemm::Epilogue;
use super::pack;
use faer::reborrow::ReborrowMut as _;
use faer::{Accum, MatMut, MatRef};
use std::arch::x86_64::{
    __m512, __m512bh, __m512i, _mm512_cvtne2ps_pbh, _mm512_dpbf16_ps, _mm512_i32scatter_epi32,
    _mm512_loadu_si512, _mm512_maskz_loadu_ps, _mm512_permutexvar_epi16, _mm512_set1_epi32,
    _mm512_setzero_ps, _mm512_storeu_ps, _mm512_storeu_si512,
};
use std::sync::OnceLock;

/// bf16 values in one packed block: 16 rows of 64 bytes.
pub const BLOCK: usize = 512;

/// Proof that this process may run the f32 products' epilogue pass wider than the
/// x86-64 baseline's SSE, and at which width ([`WideEpilogue::epilogue_pass`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WideEpilogue(Width);

/// The vector extension a [`WideEpilogue`] runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Width {
    /// AVX-512 F: 16 floats a vector.
    Avx512,
    /// AVX2: 8 floats a vector (every x86-64 desktop of the last decade).
    Avx2,
}

impl WideEpilogue {
    /// The widest pass this CPU runs (checked once per process): AVX-512 F, else AVX2;
    /// `None` on a CPU with neither, where the pass stays at SSE width.
    pub fn get() -> Option<WideEpilogue> {
        static WIDEST: OnceLock<Option<WideEpilogue>> = OnceLock::new();
        *WIDEST.get_or_init(|| WideEpilogue::all().first().copied())
    }

    /// Every width this CPU runs, widest first: what the tests hold to the plain pass.
    pub fn all() -> Vec<WideEpilogue> {
        let mut widths = Vec::new();
        if std::arch::is_x86_feature_detected!("avx512f") {
            widths.push(WideEpilogue(Width::Avx512));
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            widths.push(WideEpilogue(Width::Avx2));
        }
        widths
    }

    /// The extension's name, for test messages and benches: `avx512f` or `avx2`.
    pub fn name(self) -> &'static str {
        match self.0 {
            Width::Avx512 => "avx512f",
            Width::Avx2 => "avx2",
        }
    }

    /// [`super::gemm::epilogue_pass`] compiled for this width (16 or 8 values a vector
    /// against SSE's 4): the same values bit for bit. Measured on a 256 x 256 output,
    /// AVX-512 1.5-3.8x faster than SSE, AVX2 1.7-2.2x on the bias epilogues.
    ///
    /// At AVX2 width the ReLU-gradient gate stays on the SSE pass: LLVM compiles its
    /// select (`v = 0 where g <= 0`) into masked stores of zero (`vpmaskmovd`), which
    /// are microcoded on AMD Zen; that pass measured 3.5x slower than SSE's there.
    /// (AVX-512's masked stores are ordinary stores with a mask register.)
    pub fn epilogue_pass(self, c: MatMut<'_, f32>, epilogue: &Epilogue<'_>) {
        match (self.0, epilogue) {
            // SAFETY: a token of this width exists only where AVX-512 F was detected
            // (`all`, the one place that makes them).
            (Width::Avx512, _) => unsafe { epilogue_avx512(c, epilogue) },
            (Width::Avx2, Epilogue::Gate(_)) => super::gemm::epilogue_pass(c, epilogue),
            // SAFETY: a token of this width exists only where AVX2 was detected (`all`).
            (Width::Avx2, _) => unsafe { epilogue_avx2(c, epilogue) },
        }
    }
}

/// [`super::gemm::epilogue_pass`], inlined here with AVX-512 enabled.
#[target_feature(enable = "avx512f")]
fn epilogue_avx512(c: MatMut<'_, f32>, epilogue: &Epilogue<'_>) {
    super::gemm::epilogue_pass(c, epilogue);
}

/// [`super::gemm::epilogue_pass`], inlined here with AVX2 enabled.
#[target_feature(enable = "avx2")]
fn epilogue_avx2(c: MatMut<'_, f32>, epilogue: &Epilogue<'_>) {
    super::gemm::epilogue_pass(c, epilogue);
}

/// Proof that this process may run AMX bf16 instructions.
#[derive(Clone, Copy, Debug)]
pub struct Amx(());

/// Proof that this process may run AVX-512 F, BW and BF16 instructions: the packers'
/// and the vector kernel's. Every machine with [`Amx`] has them ([`Amx::vector`]).
#[derive(Clone, Copy, Debug)]
pub struct Bf16Vector(());

impl Bf16Vector {
    /// The token, if this CPU has AVX-512 F, BW and BF16 (checked once per process).
    pub fn get() -> Option<Bf16Vector> {
        static AVAILABLE: OnceLock<bool> = OnceLock::new();
        AVAILABLE
            .get_or_init(|| {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512bf16")
            })
            .then_some(Bf16Vector(()))
    }
}

/// The tile configuration `ldtilecfg` reads: palette 1, all eight tiles 16 rows of
/// 64 bytes (tiles 0-3 accumulate `D`, 4-5 hold `TA`, 6-7 hold `TB`).
#[repr(C, align(64))]
struct TileConfig {
    palette: u8,
    start_row: u8,
    reserved: [u8; 14],
    colsb: [u16; 8],
    reserved2: [u16; 8],
    rows: [u8; 8],
    reserved3: [u8; 8],
}

static CONFIG: TileConfig = TileConfig {
    palette: 1,
    start_row: 0,
    reserved: [0; 14],
    colsb: [64; 8],
    reserved2: [0; 8],
    rows: [16; 8],
    reserved3: [0; 8],
};

/// `arch_prctl` code that asks for an extended state component.
const ARCH_REQ_XCOMP_PERM: libc::c_ulong = 0x1023;
/// `arch_prctl` code that reads the permitted components.
const ARCH_GET_XCOMP_PERM: libc::c_ulong = 0x1022;
/// XSAVE component 18: the tile data.
const XFEATURE_XTILEDATA: libc::c_ulong = 18;

/// Whether the CPU has AMX-TILE and AMX-BF16 (CPUID leaf 7, EDX bits 24 and 22) and
/// AVX-512 F, BW and BF16 (the packers use them).
fn cpu_has_amx_bf16() -> bool {
    if !(std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512bf16"))
    {
        return false;
    }
    // leaf 7 is defined wherever the maximum leaf (leaf 0's EAX) reaches it
    if std::arch::x86_64::__cpuid(0).eax < 7 {
        return false;
    }
    let leaf7 = std::arch::x86_64::__cpuid_count(7, 0);
    let tile = leaf7.edx & (1 << 24) != 0;
    let bf16 = leaf7.edx & (1 << 22) != 0;
    tile && bf16
}

/// Asks Linux for the tile data state and checks that it was granted.
fn kernel_grants_tiles() -> bool {
    // SAFETY: arch_prctl with these codes reads or sets a per-process permission bit;
    // it touches no memory of ours except `perm`, a live local the kernel writes.
    unsafe {
        if libc::syscall(
            libc::SYS_arch_prctl,
            ARCH_REQ_XCOMP_PERM,
            XFEATURE_XTILEDATA,
        ) != 0
        {
            return false;
        }
        let mut perm: u64 = 0;
        if libc::syscall(libc::SYS_arch_prctl, ARCH_GET_XCOMP_PERM, &raw mut perm) != 0 {
            return false;
        }
        perm & (1 << XFEATURE_XTILEDATA) != 0
    }
}

impl Amx {
    /// The token, if this CPU has AMX bf16 and the kernel lets this process use it
    /// (checked once per process; the permission is asked for on the first call).
    pub fn get() -> Option<Amx> {
        static AVAILABLE: OnceLock<bool> = OnceLock::new();
        AVAILABLE
            .get_or_init(|| cpu_has_amx_bf16() && kernel_grants_tiles())
            .then_some(Amx(()))
    }

    /// The vector token (AMX's checks include AVX-512 F, BW and BF16).
    pub fn vector(self) -> Bf16Vector {
        Bf16Vector(())
    }
}

/// The token of a bf16 unit, which a packed product runs on.
#[derive(Clone, Copy, Debug)]
pub enum Unit {
    /// AMX tiles.
    Tiles(Amx),
    /// AVX-512 BF16 vectors.
    Vectors(Bf16Vector),
}

impl Unit {
    /// The packers' token (both units have the vectors).
    pub fn vector(self) -> Bf16Vector {
        match self {
            Unit::Tiles(amx) => amx.vector(),
            Unit::Vectors(v) => v,
        }
    }

    /// `c = (TA TB)^T` (`Accum::Replace`) or `c += (TA TB)^T` (`Accum::Add`) over packed
    /// operands, `c` being `m x n`: `ta` holds the `n` rows of `TA` and `tb` the `m`
    /// columns of `TB`, each in `kblocks` blocks of [`BLOCK`] bf16 along `k` (the
    /// layouts of [`super::pack`]). Each 32 x 32 block of `c^T` is computed into a 4 KB
    /// buffer (`block` on the tiles, `vector_block` on the vectors: the same result
    /// up to the order of each entry's f32 sum) and copied into `c`'s columns.
    ///
    /// # Panics
    /// If `ta` or `tb` is shorter than its blocks, `kblocks` is zero, or an epilogue
    /// comes with `Accum::Add`.
    pub fn product(
        self,
        ta: &[u16],
        tb: &[u16],
        kblocks: usize,
        c: MatMut<'_, f32>,
        accum: Accum,
        epilogue: Epilogue<'_>,
    ) {
        match self {
            Unit::Tiles(_) => {
                // the tiles are configured before the first block, once `blocks` has
                // checked the operands, and released after the last
                let mut configured = false;
                blocks(ta, tb, kblocks, c, accum, epilogue, |a, b, d| {
                    if !configured {
                        // SAFETY: the token proves the CPU has AMX-TILE and the kernel
                        // granted the tile state to this process; CONFIG is a valid
                        // palette-1 configuration in a live, 64-byte-aligned static.
                        unsafe {
                            std::arch::asm!(
                                "ldtilecfg [{cfg}]",
                                cfg = in(reg) &raw const CONFIG,
                                options(nostack, readonly, preserves_flags),
                            );
                        }
                        configured = true;
                    }
                    // SAFETY: the configuration is loaded; `blocks` hands over two
                    // blocks' spans of each operand.
                    unsafe { block(a, b, kblocks, d) };
                });
                if configured {
                    // SAFETY: releases the tile state of this thread (tiles back to their
                    // initial, unconfigured state, so context switches need not save
                    // them); no operands.
                    unsafe {
                        std::arch::asm!("tilerelease", options(nostack, nomem, preserves_flags));
                    }
                }
            }
            // SAFETY: the token proves AVX-512 F, BW and BF16; `blocks` hands over two
            // blocks' spans of each operand.
            Unit::Vectors(_) => blocks(ta, tb, kblocks, c, accum, epilogue, |a, b, d| unsafe {
                vector_block(a, b, kblocks, d);
            }),
        }
    }
}

/// Every 32 x 32 block of `c = (TA TB)^T` (or `c += ...`), each computed into a buffer
/// by `block` (from its two row blocks of `ta` and two column blocks of `tb`) and
/// written out through `epilogue` ([`write_block`]), for the two products above.
///
/// # Panics
/// If `ta` or `tb` is shorter than its blocks, `kblocks` is zero, or an epilogue comes
/// with `Accum::Add`.
fn blocks(
    ta: &[u16],
    tb: &[u16],
    kblocks: usize,
    mut c: MatMut<'_, f32>,
    accum: Accum,
    epilogue: Epilogue<'_>,
    mut block: impl FnMut(&[u16], &[u16], &mut [f32; 1024]),
) {
    let (m, n) = (c.nrows(), c.ncols());
    let (row_pairs, col_pairs) = (pack::block_pairs(n), pack::block_pairs(m));
    assert!(kblocks > 0, "a bf16 product needs at least one k block");
    assert!(
        matches!(epilogue, Epilogue::None) || matches!(accum, Accum::Replace),
        "an epilogue follows a product that replaces c"
    );
    let span = kblocks * BLOCK;
    assert!(
        ta.len() >= row_pairs * 2 * span,
        "TA shorter than its blocks"
    );
    assert!(
        tb.len() >= col_pairs * 2 * span,
        "TB shorter than its blocks"
    );
    // two buffers: block b's tiles are stored into one while block b - 1's are
    // copied out of the other, so the copy overlaps the tile unit's work instead of
    // waiting for its last store (measured: 3.4 TFLOP/s without any copy, 0.5 with
    // the copy after each block's store)
    let mut bufs = [[0.0f32; 1024]; 2];
    let mut pending: Option<(usize, usize, usize)> = None;
    // j outer: a pair of TB's column blocks stays in L1 while TA (the smaller
    // operand in the networks' products) streams past it
    let mut count = 0;
    for j in 0..col_pairs {
        let b = &tb[2 * j * span..(2 * j + 2) * span];
        for i in 0..row_pairs {
            let a = &ta[2 * i * span..(2 * i + 2) * span];
            let slot = count % 2;
            count += 1;
            block(a, b, &mut bufs[slot]);
            if let Some((pi, pj, ps)) = pending.replace((i, j, slot)) {
                write_block(&mut bufs[ps], pi, pj, c.rb_mut(), accum, &epilogue);
            }
        }
    }
    if let Some((pi, pj, ps)) = pending {
        write_block(&mut bufs[ps], pi, pj, c.rb_mut(), accum, &epilogue);
    }
}

/// One 32 x 32 block of `D = TA TB`, `a` holding its two row blocks and `b` its two
/// column blocks (`kblocks` blocks each), into `d` as four 16 x 16 tiles (tile
/// `(r, t)` at `(2 r + t) * 256`, row-major).
///
/// Tiles are stored into this L1-resident buffer and copied out by ordinary stores:
/// stored straight into a network's column-major matrix (columns 4 KB apart at 1024
/// rows) they were slower, measured.
///
/// # Safety
/// The tile configuration is loaded on this thread; `a` and `b` hold at least
/// `2 kblocks` blocks each.
unsafe fn block(a: &[u16], b: &[u16], kblocks: usize, d: &mut [f32; 1024]) {
    debug_assert!(a.len() >= 2 * kblocks * BLOCK && b.len() >= 2 * kblocks * BLOCK);
    let (a0, a1) = (a.as_ptr(), a.as_ptr().wrapping_add(kblocks * BLOCK));
    let (b0, b1) = (b.as_ptr(), b.as_ptr().wrapping_add(kblocks * BLOCK));
    let out = d.as_mut_ptr();
    // SAFETY: the caller's guarantees: every `tileloadd` of the loop (stride 64, base
    // advanced by 1024 bytes per k block) reads inside `a` or `b`; the four stores
    // write the 4 KB of `d`. Only general registers named as operands change, and the
    // flags (declared by omitting preserves_flags).
    unsafe {
        std::arch::asm!(
            "tilezero tmm0",
            "tilezero tmm1",
            "tilezero tmm2",
            "tilezero tmm3",
            "2:",
            "tileloadd tmm4, [{a0} + {stride}*1]",
            "tileloadd tmm6, [{b0} + {stride}*1]",
            "tdpbf16ps tmm0, tmm4, tmm6",
            "tileloadd tmm7, [{b1} + {stride}*1]",
            "tdpbf16ps tmm1, tmm4, tmm7",
            "tileloadd tmm5, [{a1} + {stride}*1]",
            "tdpbf16ps tmm2, tmm5, tmm6",
            "tdpbf16ps tmm3, tmm5, tmm7",
            "add {a0}, 1024",
            "add {a1}, 1024",
            "add {b0}, 1024",
            "add {b1}, 1024",
            "dec {k}",
            "jnz 2b",
            "tilestored [{d} + {stride}*1], tmm0",
            "add {d}, 1024",
            "tilestored [{d} + {stride}*1], tmm1",
            "add {d}, 1024",
            "tilestored [{d} + {stride}*1], tmm2",
            "add {d}, 1024",
            "tilestored [{d} + {stride}*1], tmm3",
            a0 = inout(reg) a0 => _,
            a1 = inout(reg) a1 => _,
            b0 = inout(reg) b0 => _,
            b1 = inout(reg) b1 => _,
            k = inout(reg) kblocks => _,
            d = inout(reg) out => _,
            stride = in(reg) 64usize,
            options(nostack),
        );
    }
}

/// [`block`] on AVX-512 BF16 vectors: the same 32 x 32 block of `D = TA TB` into `d`
/// in the same tile order. Eight rows of `D` at a time, each as two 16-column halves in
/// two accumulators (sixteen registers), step by step through the pairs of `k`: one
/// 64-byte row of each of `TB`'s two column blocks (sixteen columns' pairs) is loaded,
/// and each row's pair of `TA` is broadcast and multiplied into both with `vdpbf16ps`
/// (each lane: `acc += a[2p] b[2p][j] + a[2p + 1] b[2p + 1][j]`, products and sums in
/// f32).
///
/// # Safety
/// AVX-512 F, BW and BF16 are available; `a` and `b` hold at least `2 kblocks` blocks
/// each.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
unsafe fn vector_block(a: &[u16], b: &[u16], kblocks: usize, d: &mut [f32; 1024]) {
    let span = kblocks * BLOCK;
    assert!(
        a.len() >= 2 * span && b.len() >= 2 * span,
        "operands shorter than their blocks"
    );
    for chunk in 0..4 {
        let mut acc = [[_mm512_setzero_ps(); 2]; 8];
        // rows 8 chunk .. 8 chunk + 8 of TA lie in one of its two row blocks
        let (half, first) = ((8 * chunk) / 16, (8 * chunk) % 16);
        for kb in 0..kblocks {
            let (b0, b1) = (&b[kb * BLOCK..][..BLOCK], &b[span + kb * BLOCK..][..BLOCK]);
            // the eight rows' 32 values of this k block: row rr at 32 (first + rr)
            let rows = &a[half * span + kb * BLOCK + 32 * first..][..8 * 32];
            for p in 0..16 {
                // SAFETY: row p of each TB block is its 32 u16 at 32 p (p < 16), inside
                // the 512 of the block slices taken above.
                let (v0, v1) = unsafe {
                    (
                        as_bf16(_mm512_loadu_si512(b0.as_ptr().add(32 * p).cast())),
                        as_bf16(_mm512_loadu_si512(b1.as_ptr().add(32 * p).cast())),
                    )
                };
                for (rr, row_acc) in acc.iter_mut().enumerate() {
                    // SAFETY: values 2 p and 2 p + 1 of row rr are u16 number 32 rr + 2 p
                    // and the next, inside the 256 of `rows` (rr < 8, p < 16); the read
                    // takes the pair as one unaligned u32 (lower address, lower half).
                    let pair = unsafe {
                        rows.as_ptr()
                            .add(32 * rr + 2 * p)
                            .cast::<i32>()
                            .read_unaligned()
                    };
                    let av = as_bf16(_mm512_set1_epi32(pair));
                    row_acc[0] = _mm512_dpbf16_ps(row_acc[0], av, v0);
                    row_acc[1] = _mm512_dpbf16_ps(row_acc[1], av, v1);
                }
            }
        }
        for (rr, row_acc) in acc.iter().enumerate() {
            let row = 8 * chunk + rr;
            for (t, v) in row_acc.iter().enumerate() {
                let out = &mut d[(2 * (row / 16) + t) * 256 + (row % 16) * 16..][..16];
                // SAFETY: `out` is 16 f32, the 64 bytes the store writes.
                unsafe { _mm512_storeu_ps(out.as_mut_ptr(), *v) };
            }
        }
    }
}

/// The 32 bf16 lanes of a 512-bit integer vector.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
fn as_bf16(v: __m512i) -> __m512bh {
    // SAFETY: both types are 64 bytes of plain lanes; any bit pattern is valid in each.
    unsafe { std::mem::transmute::<__m512i, __m512bh>(v) }
}

/// Writes (or adds) block `(i, j)` of `D = c^T`, held in `d` as four 16 x 16 tiles,
/// into `c`: sixteen floats at a time where the block lies inside a column-major `c`,
/// else value by value ([`scatter`]).
fn write_block(
    d: &mut [f32; 1024],
    i: usize,
    j: usize,
    c: MatMut<'_, f32>,
    accum: Accum,
    epilogue: &Epilogue<'_>,
) {
    let (m, n) = (c.nrows(), c.ncols());
    let inside = 32 * (i + 1) <= n && 32 * (j + 1) <= m;
    if !(inside && c.row_stride() == 1 && c.col_stride() > 0) {
        return scatter(d, i, j, c, accum, epilogue);
    }
    let cs = c.col_stride();
    let base = c.as_ptr_mut();
    for col in 0..32 {
        let (r, rr) = (col / 16, col % 16);
        // rows 32 j .. 32 j + 32 of column 32 i + col: tiles (r, 0) and (r, 1), row rr
        let dst = base
            .wrapping_add(32 * j)
            .wrapping_offset((32 * i + col) as isize * cs);
        // SAFETY: the block lies inside c (checked above), whose columns are contiguous
        // (row stride 1) and `cs` floats apart: rows 32 j .. 32 j + 32 of this column
        // are c's own elements, borrowed mutably through `c`.
        let dst = unsafe { std::slice::from_raw_parts_mut(dst, 32) };
        for (t, dst) in dst.chunks_exact_mut(16).enumerate() {
            let src = &mut d[(2 * r + t) * 256 + rr * 16..][..16];
            // the epilogue runs on the buffer (in L1, long stored) and the result is
            // written to c once: applied to c after the copy, it read back what the copy
            // had just stored, and stalled (measured: 15-19 % of a bf16 update)
            epilogue.apply(src, 32 * j + 16 * t, 32 * i + col);
            match accum {
                Accum::Replace => dst.copy_from_slice(src),
                Accum::Add => dst.iter_mut().zip(&*src).for_each(|(d, s)| *d += s),
            }
        }
    }
}

/// Writes (or adds) the part of block `(i, j)` of `D = c^T`, held in `d` as four
/// 16 x 16 tiles, that lies inside `c`.
fn scatter(
    d: &[f32; 1024],
    i: usize,
    j: usize,
    mut c: MatMut<'_, f32>,
    accum: Accum,
    epilogue: &Epilogue<'_>,
) {
    let (m, n) = (c.nrows(), c.ncols());
    for r in 0..2 {
        for rr in 0..16 {
            let col = 32 * i + 16 * r + rr;
            if col >= n {
                return;
            }
            for t in 0..2 {
                for tt in 0..16 {
                    let row = 32 * j + 16 * t + tt;
                    if row >= m {
                        break;
                    }
                    let v = d[(2 * r + t) * 256 + rr * 16 + tt];
                    let e = c.rb_mut().get_mut(row, col);
                    *e = match accum {
                        Accum::Replace => v,
                        Accum::Add => *e + v,
                    };
                    epilogue.apply(std::slice::from_mut(e), row, col);
                }
            }
        }
    }
}

/// FLOP of one pass of [`Amx::tile_peak`]'s loop: four 16 x 16 x 32 tile products.
pub const TILE_PEAK_FLOPS: f64 = 4.0 * 2.0 * 16.0 * 16.0 * 32.0;

impl Amx {
    /// Runs `passes` passes of a loop of tile products on tiles already loaded (no
    /// memory traffic): the most this core's tiles can do, for the bench's bound.
    pub fn tile_peak(self, passes: usize) {
        let src = [0u16; BLOCK];
        // SAFETY: as in `product`: the token proves AMX is usable; the configuration is a
        // valid static; the two loads read the 1 KB of `src`. Only the named general
        // registers and the flags change; the tiles are released at the end.
        unsafe {
            std::arch::asm!(
                "ldtilecfg [{cfg}]",
                "tileloadd tmm4, [{src} + {stride}*1]",
                "tileloadd tmm6, [{src} + {stride}*1]",
                "tilezero tmm0",
                "tilezero tmm1",
                "tilezero tmm2",
                "tilezero tmm3",
                "2:",
                "tdpbf16ps tmm0, tmm4, tmm6",
                "tdpbf16ps tmm1, tmm4, tmm6",
                "tdpbf16ps tmm2, tmm4, tmm6",
                "tdpbf16ps tmm3, tmm4, tmm6",
                "dec {n}",
                "jnz 2b",
                "tilerelease",
                cfg = in(reg) &raw const CONFIG,
                src = in(reg) src.as_ptr(),
                stride = in(reg) 64usize,
                n = inout(reg) passes.max(1) => _,
                options(nostack, readonly),
            );
        }
    }
}

/// FLOP of one pass of [`Bf16Vector::dot_peak`]'s loop: twelve `vdpbf16ps`, each 16
/// lanes of two multiply-adds.
pub const DOT_PEAK_FLOPS: f64 = 12.0 * 16.0 * 2.0 * 2.0;

impl Bf16Vector {
    /// Runs `passes` passes of twelve independent `vdpbf16ps` on registers (twelve
    /// accumulators cover the latency on two pipes): the most this core's vectors can
    /// do in bf16, for the bench's bound.
    pub fn dot_peak(self, passes: usize) {
        // SAFETY: the token proves AVX-512 BF16; the loop touches only zmm0-zmm11,
        // zmm14 and zmm15 (declared clobbered), the named counter and the flags, and no
        // memory.
        unsafe {
            std::arch::asm!(
                "vpxord zmm14, zmm14, zmm14",
                "vpxord zmm15, zmm15, zmm15",
                "2:",
                "vdpbf16ps zmm0, zmm14, zmm15",
                "vdpbf16ps zmm1, zmm14, zmm15",
                "vdpbf16ps zmm2, zmm14, zmm15",
                "vdpbf16ps zmm3, zmm14, zmm15",
                "vdpbf16ps zmm4, zmm14, zmm15",
                "vdpbf16ps zmm5, zmm14, zmm15",
                "vdpbf16ps zmm6, zmm14, zmm15",
                "vdpbf16ps zmm7, zmm14, zmm15",
                "vdpbf16ps zmm8, zmm14, zmm15",
                "vdpbf16ps zmm9, zmm14, zmm15",
                "vdpbf16ps zmm10, zmm14, zmm15",
                "vdpbf16ps zmm11, zmm14, zmm15",
                "dec {n}",
                "jnz 2b",
                n = inout(reg) passes.max(1) => _,
                out("zmm0") _, out("zmm1") _, out("zmm2") _, out("zmm3") _,
                out("zmm4") _, out("zmm5") _, out("zmm6") _, out("zmm7") _,
                out("zmm8") _, out("zmm9") _, out("zmm10") _, out("zmm11") _,
                out("zmm14") _, out("zmm15") _,
                options(nostack, nomem),
            );
        }
    }
}

/// Runs `passes` passes of eight independent fused multiply-adds on registers, the widest
/// this CPU has (AVX-512 F: 16 lanes; else AVX2 with FMA: 8 lanes), for the bench's f32
/// bound; returns the FLOP of one pass, or `None` where the CPU has neither.
///
/// Eight accumulators cover the FMA latency (4 cycles) on two pipes, on Intel and AMD.
pub fn fma_peak(passes: usize) -> Option<f64> {
    let n = passes.max(1);
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: AVX-512 F was detected just above; the loop touches only zmm0-zmm9
        // (declared clobbered), the named counter and the flags, and no memory.
        unsafe {
            std::arch::asm!(
                "vxorps xmm8, xmm8, xmm8",
                "vxorps xmm9, xmm9, xmm9",
                "2:",
                "vfmadd231ps zmm0, zmm8, zmm9",
                "vfmadd231ps zmm1, zmm8, zmm9",
                "vfmadd231ps zmm2, zmm8, zmm9",
                "vfmadd231ps zmm3, zmm8, zmm9",
                "vfmadd231ps zmm4, zmm8, zmm9",
                "vfmadd231ps zmm5, zmm8, zmm9",
                "vfmadd231ps zmm6, zmm8, zmm9",
                "vfmadd231ps zmm7, zmm8, zmm9",
                "dec {n}",
                "jnz 2b",
                n = inout(reg) n => _,
                out("zmm0") _, out("zmm1") _, out("zmm2") _, out("zmm3") _,
                out("zmm4") _, out("zmm5") _, out("zmm6") _, out("zmm7") _,
                out("zmm8") _, out("zmm9") _,
                options(nostack, nomem),
            );
        }
        return Some(8.0 * 2.0 * 16.0);
    }
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: AVX2 and FMA were detected just above; the loop touches only ymm0-ymm9
        // (declared clobbered), the named counter and the flags, and no memory.
        unsafe {
            std::arch::asm!(
                "vxorps xmm8, xmm8, xmm8",
                "vxorps xmm9, xmm9, xmm9",
                "2:",
                "vfmadd231ps ymm0, ymm8, ymm9",
                "vfmadd231ps ymm1, ymm8, ymm9",
                "vfmadd231ps ymm2, ymm8, ymm9",
                "vfmadd231ps ymm3, ymm8, ymm9",
                "vfmadd231ps ymm4, ymm8, ymm9",
                "vfmadd231ps ymm5, ymm8, ymm9",
                "vfmadd231ps ymm6, ymm8, ymm9",
                "vfmadd231ps ymm7, ymm8, ymm9",
                "dec {n}",
                "jnz 2b",
                n = inout(reg) n => _,
                out("ymm0") _, out("ymm1") _, out("ymm2") _, out("ymm3") _,
                out("ymm4") _, out("ymm5") _, out("ymm6") _, out("ymm7") _,
                out("ymm8") _, out("ymm9") _,
                options(nostack, nomem),
            );
        }
        return Some(8.0 * 2.0 * 8.0);
    }
    None
}

/// `vpermw` indices that interleave the two halves of 32 bf16: `e0 o0 e1 o1 ...`.
static INTERLEAVE: [u16; 32] = {
    let mut idx = [0u16; 32];
    let mut i = 0;
    while i < 16 {
        idx[2 * i] = i as u16;
        idx[2 * i + 1] = 16 + i as u16;
        i += 1;
    }
    idx
};

/// The first `n` (at most 32) lanes of a 32-lane mask, as two 16-lane halves.
fn lane_masks(n: usize) -> (u16, u16) {
    let m: u32 = if n >= 32 { u32::MAX } else { (1u32 << n) - 1 };
    (m as u16, (m >> 16) as u16)
}

/// `lo` and `hi` rounded to 32 bf16 (ties to even), `lo`'s in the lower half.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
fn bf16x32(lo: __m512, hi: __m512) -> __m512i {
    // SAFETY: both types are 64 bytes of plain lanes; any bit pattern is valid in each.
    unsafe { std::mem::transmute::<__m512bh, __m512i>(_mm512_cvtne2ps_pbh(hi, lo)) }
}

/// Rounds the `n <= 32` f32 at `p` (the rest read as zero) to 32 bf16.
///
/// # Safety
/// AVX-512 F and BF16 must be available and `p .. p + n` readable (masked lanes are
/// not read, so nothing past them need be).
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
unsafe fn round32(p: *const f32, n: usize) -> __m512i {
    let (lo, hi) = lane_masks(n);
    // SAFETY: the caller guarantees the first n values are readable; masked-off lanes
    // are not accessed (AVX-512 masked loads suppress faults), and `p + 16` is only
    // dereferenced in the lanes below n.
    unsafe {
        let lo = _mm512_maskz_loadu_ps(lo, p);
        let hi = _mm512_maskz_loadu_ps(hi, p.wrapping_add(16));
        bf16x32(lo, hi)
    }
}

/// Rows layout from a row-major `R x K` source at `p` with row stride `rs`.
///
/// # Safety
/// AVX-512 F, BW and BF16 available; row `i` of the source is the `k` f32 at
/// `p + i rs`, for `i < r`; `dst` holds the layout of `r x k` ([`pack::rows`]).
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
unsafe fn rows_from_row_major(p: *const f32, rs: isize, r: usize, k: usize, dst: &mut [u16]) {
    let kb = pack::kblocks(k);
    for row in 0..r {
        let src = p.wrapping_offset(row as isize * rs);
        for b in 0..kb {
            let at = ((row / 16) * kb + b) * BLOCK + (row % 16) * 32;
            let slot = &mut dst[at..at + 32];
            // SAFETY: values 32 b .. min(k, 32 b + 32) of the row are in the source; the
            // 64-byte store writes exactly `slot`.
            unsafe {
                let v = round32(src.add(32 * b), (k - 32 * b).min(32));
                _mm512_storeu_si512(slot.as_mut_ptr().cast(), v);
            }
        }
    }
}

/// VNNI layout from a row-major `K x C` source at `p` with row stride `rs`: rows
/// `2 q` and `2 q + 1` rounded together and interleaved.
///
/// # Safety
/// As [`rows_from_row_major`], for a `k x c` source and [`pack::vnni`]'s layout.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
unsafe fn vnni_from_row_major(p: *const f32, rs: isize, k: usize, c: usize, dst: &mut [u16]) {
    let kb = pack::kblocks(k);
    // SAFETY: INTERLEAVE is 64 readable bytes.
    let idx = unsafe { _mm512_loadu_si512(INTERLEAVE.as_ptr().cast()) };
    for q in 0..k.div_ceil(2) {
        let even = p.wrapping_offset((2 * q) as isize * rs);
        let odd = p.wrapping_offset((2 * q + 1) as isize * rs);
        for cb in 0..c.div_ceil(16) {
            let n = (c - 16 * cb).min(16);
            let at = (cb * kb + q / 16) * BLOCK + (q % 16) * 32;
            let slot = &mut dst[at..at + 32];
            // SAFETY: columns 16 cb .. 16 cb + n of row 2 q exist, and of row 2 q + 1
            // when it exists (otherwise none of it is read); the store writes `slot`.
            unsafe {
                let (lo, _) = lane_masks(n);
                let e = _mm512_maskz_loadu_ps(lo, even.add(16 * cb));
                let o = if 2 * q + 1 < k {
                    _mm512_maskz_loadu_ps(lo, odd.add(16 * cb))
                } else {
                    _mm512_maskz_loadu_ps(0, odd)
                };
                let v = bf16x32(e, o);
                _mm512_storeu_si512(slot.as_mut_ptr().cast(), _mm512_permutexvar_epi16(idx, v));
            }
        }
    }
}

/// VNNI layout from a column-major `K x C` source at `p` with column stride `cs`:
/// each column's pairs of rows are neighbours, so a column's 32 rounded values are 16
/// pairs, scattered down the block's rows.
///
/// # Safety
/// As [`vnni_from_row_major`], column `j` being the `k` f32 at `p + j cs`.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
unsafe fn vnni_from_col_major(p: *const f32, cs: isize, k: usize, c: usize, dst: &mut [u16]) {
    let kb = pack::kblocks(k);
    // u32 offsets of pair q = 0..16 within a block, for one column
    let mut offsets = [0i32; 16];
    for (q, o) in offsets.iter_mut().enumerate() {
        *o = 16 * q as i32;
    }
    // SAFETY: `offsets` is 64 readable bytes.
    let offsets = unsafe { _mm512_loadu_si512(offsets.as_ptr().cast()) };
    for col in 0..c {
        let src = p.wrapping_offset(col as isize * cs);
        for b in 0..kb {
            let block = &mut dst[(col / 16 * kb + b) * BLOCK..][..BLOCK];
            // SAFETY: rows 32 b .. min(k, 32 b + 32) of the column are in the source; the
            // scatter writes u32 number 16 q + col % 16 of `block`, q < 16, all inside
            // its 256 u32.
            unsafe {
                let v = round32(src.add(32 * b), (k - 32 * b).min(32));
                let base = block.as_mut_ptr().cast::<u32>().add(col % 16);
                _mm512_i32scatter_epi32::<4>(base.cast(), offsets, v);
            }
        }
    }
}

/// Rows layout from a column-major `R x K` source at `p` with column stride `cs`:
/// columns `2 t` and `2 t + 1` are rounded together and interleaved, giving each row's
/// pair of values for those columns, scattered down the block's rows.
///
/// # Safety
/// As [`rows_from_row_major`], column `j` being the `r` f32 at `p + j cs`.
#[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
unsafe fn rows_from_col_major(p: *const f32, cs: isize, r: usize, k: usize, dst: &mut [u16]) {
    let kb = pack::kblocks(k);
    // SAFETY: INTERLEAVE and `rows` are 64 readable bytes each.
    let (idx, rows) = unsafe {
        let mut rows = [0i32; 16];
        for (q, o) in rows.iter_mut().enumerate() {
            *o = 16 * q as i32;
        }
        (
            _mm512_loadu_si512(INTERLEAVE.as_ptr().cast()),
            _mm512_loadu_si512(rows.as_ptr().cast()),
        )
    };
    for t in 0..k.div_ceil(2) {
        let even = p.wrapping_offset((2 * t) as isize * cs);
        let odd = p.wrapping_offset((2 * t + 1) as isize * cs);
        for rb in 0..r.div_ceil(16) {
            let n = (r - 16 * rb).min(16);
            let block = &mut dst[(rb * kb + t / 16) * BLOCK..][..BLOCK];
            // SAFETY: rows 16 rb .. 16 rb + n of column 2 t exist, and of column 2 t + 1
            // when it exists (otherwise none of it is read); the scatter writes u32
            // number 16 q + t % 16 of `block`, q < 16, all inside its 256 u32.
            unsafe {
                let (lo, _) = lane_masks(n);
                let e = _mm512_maskz_loadu_ps(lo, even.add(16 * rb));
                let o = if 2 * t + 1 < k {
                    _mm512_maskz_loadu_ps(lo, odd.add(16 * rb))
                } else {
                    _mm512_maskz_loadu_ps(0, odd)
                };
                let v = bf16x32(e, o);
                let base = block.as_mut_ptr().cast::<u32>().add(t % 16);
                _mm512_i32scatter_epi32::<4>(base.cast(), rows, _mm512_permutexvar_epi16(idx, v));
            }
        }
    }
}

/// Sizes `dst` for `len` values, zeroed only where the packer leaves padding (an
/// operand whose dimensions are not whole blocks); a packer writes every other slot.
fn size_for(dst: &mut Vec<u16>, len: usize, padded: bool) {
    dst.resize(len, 0);
    if padded {
        dst.fill(0);
    }
}

impl Bf16Vector {
    /// [`pack::rows`], 32 values at a time where the source is row- or column-major.
    pub fn pack_rows(self, src: MatRef<'_, f32>, dst: &mut Vec<u16>) {
        let (r, k) = (src.nrows(), src.ncols());
        let row_major = src.col_stride() == 1;
        if !(row_major || src.row_stride() == 1) || r == 0 || k == 0 {
            return pack::rows(src, dst);
        }
        let len = pack::block_pairs(r) * 2 * pack::kblocks(k) * BLOCK;
        size_for(dst, len, r % 32 != 0 || k % 32 != 0);
        // SAFETY: the token proves AVX-512 F, BW and BF16; a view with unit column stride
        // holds its r rows of k values at `as_ptr() + i row_stride()`, one with unit row
        // stride its k columns of r values at `as_ptr() + j col_stride()`; `dst` was
        // just sized for the layout.
        unsafe {
            if row_major {
                rows_from_row_major(src.as_ptr(), src.row_stride(), r, k, dst);
            } else {
                rows_from_col_major(src.as_ptr(), src.col_stride(), r, k, dst);
            }
        }
    }

    /// [`pack::vnni`], 32 values at a time where the source is row- or column-major.
    pub fn pack_vnni(self, src: MatRef<'_, f32>, dst: &mut Vec<u16>) {
        let (k, c) = (src.nrows(), src.ncols());
        let row_major = src.col_stride() == 1;
        if !(row_major || src.row_stride() == 1) || k == 0 || c == 0 {
            return pack::vnni(src, dst);
        }
        let len = pack::block_pairs(c) * 2 * pack::kblocks(k) * BLOCK;
        size_for(dst, len, c % 32 != 0 || k % 32 != 0);
        // SAFETY: as in `pack_rows`, for rows (unit column stride) or for columns (unit
        // row stride) of the k x c view.
        unsafe {
            if row_major {
                vnni_from_row_major(src.as_ptr(), src.row_stride(), k, c, dst);
            } else {
                vnni_from_col_major(src.as_ptr(), src.col_stride(), k, c, dst);
            }
        }
    }
}
