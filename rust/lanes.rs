//! Lane types: the physics is written once, generic over [`Lane`], and instantiated for
//! `f64` (one environment, the reference path) and for [`F64x4`] (four environments side by
//! side, structure of arrays).
//!
//! Every [`F64x4`] operation is the `f64` operation applied lane by lane — the same IEEE
//! rounding, no fused multiply-add, negation by flipping the sign bit (as `-x` on an `f64`,
//! so `-(+0.0)` is `-0.0`) — so a lane computes exactly the numbers the scalar path computes
//! for the same inputs, bit for bit. The type is a plain `[f64; 4]` with `#[inline(always)]`
//! operations: the compiler vectorises them for the target features of the function they are
//! inlined into, so the same code runs as SSE2 in the portable build and as AVX2 in the
//! kernels compiled for x86-64-v3 ([`LanePath::V3`]), chosen at run time.
//!
//! Branches of the scalar code that depend on the data (the calm-wind shortcut, a strip at
//! rest in the air, the symmetric-wing shortcut, a blend in progress) become per-lane masks
//! ([`Lane::Mask`]): both sides are computed where the lanes disagree and each lane takes the
//! side its scalar run would have taken, so the result never depends on the neighbours.

use num_traits::{One, Zero};
use std::fmt::Debug;
use std::ops::SubAssign;
use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, DivAssign, Mul, MulAssign, Neg, Not, Sub};

/// A per-lane boolean of a [`Lane`] type (`bool` for `f64`).
pub trait LaneMask:
    Copy + Default + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self>
{
    /// Every lane `b`.
    fn splat(b: bool) -> Self;
    /// True if any lane is set.
    fn any(self) -> bool;
    /// True if every lane is set.
    fn all(self) -> bool;
    /// Lane `i`.
    fn lane(self, i: usize) -> bool;
    /// The mask of `f(i)` for each lane `i`.
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self;
}

/// A number of one or more `f64` lanes with the arithmetic the physics uses. Implemented by
/// `f64` (one lane) and [`F64x4`]; every operation is the `f64` one lane by lane.
pub trait Lane:
    Copy
    + Default
    + Debug
    + PartialEq
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Zero
    + One
{
    /// Number of lanes.
    const LANES: usize;
    /// Per-lane boolean.
    type Mask: LaneMask;
    /// Per-lane small integer (a table index).
    type Index: Copy + Default;

    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// Two numbers of which lane `i` is `f(i)`.
    fn from_fn2(f: impl FnMut(usize) -> (f64, f64)) -> (Self, Self);
    /// `f` of every lane (for the rare libm calls: `tanh`, large sine arguments).
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self::from_fn(|i| f(self.lane(i)))
    }
    /// `f` of every lane, as a mask.
    #[inline(always)]
    fn map_mask(self, f: impl Fn(f64) -> bool) -> Self::Mask {
        Self::Mask::from_fn(|i| f(self.lane(i)))
    }
    /// Square root.
    fn sqrt(self) -> Self;
    /// Absolute value (clears the sign bit).
    fn abs(self) -> Self;
    /// `|self|` with the sign of `sign` (bit operations, exact).
    fn copysign(self, sign: Self) -> Self;
    /// `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self >= other`.
    fn ge(self, other: Self) -> Self::Mask;
    /// `self == other` (IEEE: `-0.0 == 0.0`, NaN unequal).
    fn eq_lane(self, other: Self) -> Self::Mask;
    /// `a` where `m`, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// `self` where `m`, else `+0.0` (by clearing the bits: also replaces a NaN).
    fn keep(self, m: Self::Mask) -> Self;
    /// `i` where `m`, else 0.
    fn index_where(m: Self::Mask, i: u64) -> Self::Index;
    /// `i + 1` where `m`.
    fn index_add(i: Self::Index, m: Self::Mask) -> Self::Index;
    /// Index lane `l`.
    fn index_lane(i: Self::Index, l: usize) -> usize;
}

impl LaneMask for bool {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        b
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> bool {
        self
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> Self {
        f(0)
    }
}

impl Lane for f64 {
    const LANES: usize = 1;
    type Mask = bool;
    type Index = u64;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn from_fn2(mut f: impl FnMut(usize) -> (f64, f64)) -> (Self, Self) {
        f(0)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn eq_lane(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn keep(self, m: bool) -> Self {
        f64::from_bits(self.to_bits() & (m as u64).wrapping_neg())
    }
    #[inline(always)]
    fn index_where(m: bool, i: u64) -> u64 {
        m as u64 * i
    }
    #[inline(always)]
    fn index_add(i: u64, m: bool) -> u64 {
        i + m as u64
    }
    #[inline(always)]
    fn index_lane(i: u64, _l: usize) -> usize {
        i as usize
    }
}

/// Four `f64` lanes (four environments), each operation the `f64` one per lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(32))]
pub struct F64x4(pub [f64; 4]);

/// The mask of an [`F64x4`]: all ones (set) or all zeros per lane, like a vector compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(C, align(32))]
pub struct M64x4(pub [u64; 4]);

macro_rules! lanewise {
    ($t:ident, $trait:ident, $f:ident, $op:tt, $elem:ty) => {
        impl $trait for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: $t) -> $t {
                let (a, b) = (self.0, o.0);
                $t([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
macro_rules! lanewise_assign {
    ($t:ident, $trait:ident, $f:ident, $op:tt) => {
        impl $trait for $t {
            #[inline(always)]
            fn $f(&mut self, o: $t) {
                for i in 0..4 {
                    self.0[i] $op o.0[i];
                }
            }
        }
    };
}

lanewise!(F64x4, Add, add, +, f64);
lanewise!(F64x4, Sub, sub, -, f64);
lanewise!(F64x4, Mul, mul, *, f64);
lanewise!(F64x4, Div, div, /, f64);
lanewise_assign!(F64x4, AddAssign, add_assign, +=);
lanewise_assign!(F64x4, SubAssign, sub_assign, -=);
lanewise_assign!(F64x4, MulAssign, mul_assign, *=);
lanewise_assign!(F64x4, DivAssign, div_assign, /=);
lanewise!(M64x4, BitAnd, bitand, &, u64);
lanewise!(M64x4, BitOr, bitor, |, u64);

impl Neg for F64x4 {
    type Output = F64x4;
    /// Flips the sign bit of each lane (as `-x` on an `f64`; not `0 − x`).
    #[inline(always)]
    fn neg(self) -> F64x4 {
        F64x4(lanes4(|i| -self.0[i]))
    }
}

impl Not for M64x4 {
    type Output = M64x4;
    #[inline(always)]
    fn not(self) -> M64x4 {
        M64x4(lanes4(|i| !self.0[i]))
    }
}

impl Zero for F64x4 {
    #[inline(always)]
    fn zero() -> Self {
        F64x4([0.0; 4])
    }
    fn is_zero(&self) -> bool {
        self.0.iter().all(|x| *x == 0.0)
    }
}

impl One for F64x4 {
    #[inline(always)]
    fn one() -> Self {
        F64x4([1.0; 4])
    }
}

/// `[f(0), f(1), f(2), f(3)]` (written out: `std::array::from_fn` is not always inlined
/// into the AVX2 kernels, and a call out of them runs without AVX2).
#[inline(always)]
pub fn lanes4<T>(mut f: impl FnMut(usize) -> T) -> [T; 4] {
    [f(0), f(1), f(2), f(3)]
}

/// `[f(0), …, f(L − 1)]` for a small `L` ≥ 1, always inlined (see [`lanes4`]).
#[inline(always)]
pub fn arr<T: Copy, const L: usize>(mut f: impl FnMut(usize) -> T) -> [T; L] {
    const { assert!(L >= 1) };
    let mut a = [f(0); L];
    for (l, x) in a.iter_mut().enumerate().skip(1) {
        *x = f(l);
    }
    a
}

#[inline(always)]
fn mask_bits(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

impl LaneMask for M64x4 {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        M64x4([mask_bits(b); 4])
    }
    #[inline(always)]
    fn any(self) -> bool {
        (self.0[0] | self.0[1] | self.0[2] | self.0[3]) != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        (self.0[0] & self.0[1] & self.0[2] & self.0[3]) != 0
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> Self {
        M64x4([
            mask_bits(f(0)),
            mask_bits(f(1)),
            mask_bits(f(2)),
            mask_bits(f(3)),
        ])
    }
}

impl Lane for F64x4 {
    const LANES: usize = 4;
    type Mask = M64x4;
    type Index = [u64; 4];

    #[inline(always)]
    fn splat(x: f64) -> Self {
        F64x4([x; 4])
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        F64x4([f(0), f(1), f(2), f(3)])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn from_fn2(mut f: impl FnMut(usize) -> (f64, f64)) -> (Self, Self) {
        let r = [f(0), f(1), f(2), f(3)];
        (
            F64x4([r[0].0, r[1].0, r[2].0, r[3].0]),
            F64x4([r[0].1, r[1].1, r[2].1, r[3].1]),
        )
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F64x4(lanes4(|i| self.0[i].sqrt()))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F64x4(lanes4(|i| self.0[i].abs()))
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        let (a, s) = (self.0, sign.0);
        F64x4(lanes4(|i| a[i].copysign(s[i])))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M64x4 {
        M64x4(lanes4(|i| mask_bits(self.0[i] > o.0[i])))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> M64x4 {
        M64x4(lanes4(|i| mask_bits(self.0[i] >= o.0[i])))
    }
    #[inline(always)]
    fn eq_lane(self, o: Self) -> M64x4 {
        M64x4(lanes4(|i| mask_bits(self.0[i] == o.0[i])))
    }
    #[inline(always)]
    fn select(m: M64x4, a: Self, b: Self) -> Self {
        // bit blend, branch-free
        F64x4(lanes4(|i| {
            f64::from_bits((a.0[i].to_bits() & m.0[i]) | (b.0[i].to_bits() & !m.0[i]))
        }))
    }
    #[inline(always)]
    fn keep(self, m: M64x4) -> Self {
        F64x4(lanes4(|i| f64::from_bits(self.0[i].to_bits() & m.0[i])))
    }
    #[inline(always)]
    fn index_where(m: M64x4, i: u64) -> [u64; 4] {
        lanes4(|l| m.0[l] & i)
    }
    #[inline(always)]
    fn index_add(i: [u64; 4], m: M64x4) -> [u64; 4] {
        lanes4(|l| i[l] + (m.0[l] & 1))
    }
    #[inline(always)]
    fn index_lane(i: [u64; 4], l: usize) -> usize {
        i[l] as usize
    }
}

/// Which implementation steps groups of four environments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LanePath {
    /// One environment at a time (`f64`): the reference.
    Scalar,
    /// Four at a time in [`F64x4`], compiled for the build's target (SSE2 on a portable
    /// x86-64 wheel).
    Portable,
    /// Four at a time, the kernels compiled for AVX2 + FMA (x86-64-v3; FMA is enabled as a
    /// target feature, the code never fuses: no `mul_add`, and Rust does not contract).
    V3,
}

impl LanePath {
    /// Every path, in order.
    pub const ALL: [LanePath; 3] = [LanePath::Scalar, LanePath::Portable, LanePath::V3];

    /// `scalar`, `portable` or `v3`.
    pub fn name(self) -> &'static str {
        match self {
            LanePath::Scalar => "scalar",
            LanePath::Portable => "portable",
            LanePath::V3 => "v3",
        }
    }

    /// True if this machine can run the path (V3 needs AVX2 and FMA).
    pub fn available(self) -> bool {
        match self {
            LanePath::Scalar | LanePath::Portable => true,
            LanePath::V3 => v3_detected(),
        }
    }

    /// The path used unless told otherwise: V3 where the CPU has AVX2 and FMA, else scalar
    /// (the portable lanes, SSE2 on x86-64, measured no faster than scalar: BENCHMARKS.md).
    pub fn detected() -> LanePath {
        if v3_detected() {
            LanePath::V3
        } else {
            LanePath::Scalar
        }
    }

    /// The path of a name ([`LanePath::name`]); an error naming `field` otherwise.
    pub fn from_name(name: &str, field: &str) -> crate::CoreResult<LanePath> {
        LanePath::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| {
                crate::CoreError::config(
                    field,
                    format!("unknown lane path {name:?} (scalar, portable, v3)"),
                )
            })
    }

    /// The path a new batch uses: [`LanePath::detected`], unless the environment variable
    /// `HAWKMOTH_LANES` names one (`scalar`, `portable`, `v3`; for benchmarks and tests). An
    /// unknown name or a path this CPU lacks is an error naming `HAWKMOTH_LANES`.
    pub fn from_env() -> crate::CoreResult<LanePath> {
        match std::env::var("HAWKMOTH_LANES") {
            Ok(name) if !name.is_empty() => {
                let p = LanePath::from_name(&name, "HAWKMOTH_LANES")?;
                if !p.available() {
                    return Err(crate::CoreError::config(
                        "HAWKMOTH_LANES",
                        format!("this CPU cannot run the {name} lanes (no AVX2/FMA)"),
                    ));
                }
                Ok(p)
            }
            _ => Ok(LanePath::detected()),
        }
    }
}

#[cfg(target_arch = "x86_64")]
fn v3_detected() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(not(target_arch = "x86_64"))]
fn v3_detected() -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specials() -> Vec<f64> {
        vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            -3.7e-12,
            1e300,
            -1e-310,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            2.5,
            -7.25,
        ]
    }

    /// Each lane operation equals the `f64` one bit for bit, signed zeros and NaNs included.
    #[test]
    fn lane_operations_equal_the_scalar_ones_bit_for_bit() {
        let v = specials();
        let n = v.len();
        let bits = |x: f64| x.to_bits();
        for i in 0..n {
            for j in 0..n {
                let a = F64x4::from_fn(|l| v[(i + l) % n]);
                let b = F64x4::from_fn(|l| v[(j + 3 * l) % n]);
                for l in 0..4 {
                    let (x, y) = (a.0[l], b.0[l]);
                    let same = |p: F64x4, q: f64| {
                        assert!(
                            bits(p.0[l]) == bits(q) || (p.0[l].is_nan() && q.is_nan()),
                            "{x} {y}: {} vs {q}",
                            p.0[l]
                        )
                    };
                    same(a + b, x + y);
                    same(a - b, x - y);
                    same(a * b, x * y);
                    same(a / b, x / y);
                    same(-a, -x);
                    same(a.sqrt(), x.sqrt());
                    same(a.abs(), x.abs());
                    same(a.copysign(b), x.copysign(y));
                    assert_eq!(a.gt(b).lane(l), x > y);
                    assert_eq!(a.ge(b).lane(l), x >= y);
                    assert_eq!(a.eq_lane(b).lane(l), x == y);
                    let m = a.gt(b);
                    same(F64x4::select(m, a, b), f64::select(x > y, x, y));
                    same(a.keep(m), x.keep(x > y));
                    let mut c = a;
                    c += b;
                    same(c, x + y);
                    c -= b;
                    let mut s = x + y;
                    s -= y;
                    same(c, s);
                }
            }
        }
        // the negation is a sign flip: −(+0) = −0, unlike 0 − x
        assert_eq!((-F64x4::zero()).0[0].to_bits(), (-0.0f64).to_bits());
        assert_eq!(F64x4::zero().keep(M64x4::splat(false)).0, [0.0; 4]);
        let nan = F64x4::splat(f64::NAN).keep(M64x4::splat(false));
        assert_eq!(nan.0.map(f64::to_bits), [0; 4]);
    }

    #[test]
    fn masks_and_indices() {
        let m = M64x4::from_fn(|i| i % 2 == 0);
        assert!(m.any() && !m.all() && (m | !m).all() && !(m & !m).any());
        let i = F64x4::index_add(F64x4::index_where(!m, 5), m);
        assert_eq!(i, [1, 5, 1, 5]);
        assert_eq!(F64x4::index_lane(i, 3), 5);
        assert_eq!(f64::index_add(3, true), 4);
    }

    #[test]
    fn paths_report_availability_and_names() {
        assert!(LanePath::Scalar.available() && LanePath::Portable.available());
        for p in LanePath::ALL {
            assert_eq!(LanePath::from_name(p.name(), "x").unwrap(), p);
        }
        assert!(LanePath::from_name("avx512", "x").is_err());
        assert!(LanePath::detected().available());
    }
}
