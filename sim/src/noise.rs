//! A RealSense-like sensor model applied on top of the ideal render.
//!
//! In order: depth discontinuities (and pixels next to the background) become invalid, Gaussian
//! depth noise with RMS `σ(z) = k·z²` is added (k = 0.01 m⁻¹ gives 2 % of distance at 2 m, the
//! D435i datasheet figure, and 1 % at 1 m), depths outside the camera's range become invalid,
//! depth is quantised to the z16 unit (1 mm), and mild Gaussian noise is added to each colour
//! channel. Every draw comes from a ChaCha8 generator seeded with the episode seed and keyed by the
//! frame index, so a frame's noise does not depend on which frames were rendered before it.
//!
//! A frame needs over a million Gaussian draws; depth draws come from a 65 536-entry inverse-CDF
//! table indexed by 16 random bits (four draws per 64-bit word), which is several times faster
//! than a ziggurat per draw. The table holds Φ⁻¹((i + ½) / 65 536), so the draws are a 16-bit
//! quantile discretisation of N(0, 1): unit variance to 1e-4, tails to ±4.3σ. Colour noise, whole
//! 8-bit levels, comes from a 256-entry table of rounded quantiles (8 draws per word).
//!
//! The passes are written to vectorise: the discontinuity test over whole rows before any draw,
//! the colour levels counted as steps of the (monotone) table instead of looked up byte by byte
//! (with AVX2, and a σ whose steps are sparse enough, looked up 32 at a time from 16-entry tables
//! by the high half of the random byte, with its low half counting the few steps within).
//! The draws and their order are those of the straightforward per-pixel loop
//! (`tests::reference_apply`, which a test holds this to, frame for frame).

use std::mem::MaybeUninit;
use std::sync::OnceLock;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Φ⁻¹(p), the standard normal quantile for p in (0, 1): Acklam's rational approximation
/// (relative error below 1.2e-9, far finer than the f32 table it fills).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// Φ⁻¹((i + ½) / 65 536) for every 16-bit i: a fixed-size array, so that a lookup by a `u16`
/// needs no bounds check (and the lookups of a run of pixels vectorise).
fn normal_table() -> &'static [f32; 65536] {
    static TABLE: OnceLock<Box<[f32; 65536]>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = Box::new([0.0f32; 65536]);
        for (i, v) in t.iter_mut().enumerate() {
            *v = normal_quantile((i as f64 + 0.5) / 65536.0) as f32;
        }
        t
    })
}

/// Standard normal draws, four per 64-bit word of `rng` (the per-pixel reference's; `apply` takes
/// the same 16-bit parts of the same words in bulk).
#[cfg(test)]
struct Normals<'a> {
    rng: &'a mut ChaCha8Rng,
    table: &'static [f32; 65536],
    word: u64,
    left: u32,
}

#[cfg(test)]
impl<'a> Normals<'a> {
    fn new(rng: &'a mut ChaCha8Rng) -> Self {
        Self {
            rng,
            table: normal_table(),
            word: 0,
            left: 0,
        }
    }

    #[inline]
    fn next(&mut self) -> f32 {
        if self.left == 0 {
            self.word = self.rng.next_u64();
            self.left = 4;
        }
        let i = (self.word & 0xffff) as usize;
        self.word >>= 16;
        self.left -= 1;
        self.table[i]
    }
}

/// Colour levels added per 8-bit channel: round(σ·Φ⁻¹((i + ½) / 256)) for a random byte i (tails
/// to ±2.7σ), as the lowest level plus the count of steps at or below i (the table is monotone).
struct ColourLevels {
    table: [i16; 256],
    lowest: i16,
    /// Each i where the table rises, once per level it rises by.
    steps: Vec<u8>,
    /// The same levels by the high and low 4 bits of i, where no 16 consecutive i hold more than
    /// [`NIBBLE_STEPS`] steps (see [`NibbleLevels`]).
    nibbles: Option<NibbleLevels>,
}

/// Steps within one run of 16 bytes that [`NibbleLevels`] can count.
const NIBBLE_STEPS: usize = 4;

/// The colour levels as 16-entry tables by the high 4 bits `h` of the random byte (a byte
/// shuffle looks up 32 of them at once): the level is `base[h]` less one for each `k` where
/// `offset[k][h]` is above the low 4 bits. `base[h]` is the level at byte 16·h plus the number of
/// steps in 16·h + 1 ..= 16·h + 15, whose offsets from 16·h fill `offset[..][h]` (the rest hold
/// 0, above no low half).
#[derive(Clone, Copy, Debug, PartialEq)]
struct NibbleLevels {
    base: [i8; 16],
    offset: [[i8; 16]; NIBBLE_STEPS],
}

impl NibbleLevels {
    /// The tables for `table`'s levels (`steps` its rises), or `None` where a run of 16 holds too
    /// many steps or a level or its negation leaves the i8 range.
    fn new(table: &[i16; 256], steps: &[u8]) -> Option<Self> {
        let mut base = [0i8; 16];
        let mut offset = [[0i8; 16]; NIBBLE_STEPS];
        for h in 0..16 {
            let start = 16 * h;
            let inner: Vec<u8> = steps
                .iter()
                .copied()
                .filter(|t| (start + 1..start + 16).contains(&(*t as usize)))
                .collect();
            if inner.len() > NIBBLE_STEPS {
                return None;
            }
            let top = table[start] + inner.len() as i16;
            if table[start] < -127 || top > 127 {
                return None;
            }
            base[h] = top as i8;
            for (k, t) in inner.iter().enumerate() {
                offset[k][h] = (*t as usize - start) as i8;
            }
        }
        Some(Self { base, offset })
    }

    /// The level of random byte `b` (as the vector code computes it).
    fn level(&self, b: u8) -> i8 {
        let (h, l) = ((b >> 4) as usize, (b & 15) as i8);
        self.offset
            .iter()
            .fold(self.base[h], |level, o| level - (o[h] > l) as i8)
    }

    /// Each of `color`'s bytes with the level of the matching random byte added, saturating, 32
    /// at a time: the shuffles look the tables up, the comparisons count the steps, and a
    /// saturating add and subtract apply the level; the last bytes one at a time.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn add_avx2(&self, color: &[u8], random: &[u8], out: &mut [MaybeUninit<u8>]) {
        use std::arch::x86_64::*;
        let n = color.len().min(random.len()).min(out.len());
        let whole = n - n % 32;
        let table = |t: &[i8; 16]| {
            // SAFETY: 16 bytes are read from a 16-byte array.
            let half = unsafe { _mm_loadu_si128(t.as_ptr().cast()) };
            _mm256_broadcastsi128_si256(half)
        };
        let base = table(&self.base);
        let offsets = self.offset.map(|o| table(&o));
        let low = _mm256_set1_epi8(15);
        let zero = _mm256_setzero_si256();
        for i in (0..whole).step_by(32) {
            // SAFETY: i + 32 ≤ n, within all three slices; unaligned loads and stores.
            unsafe {
                let b = _mm256_loadu_si256(random.as_ptr().add(i).cast());
                let c = _mm256_loadu_si256(color.as_ptr().add(i).cast());
                let h = _mm256_and_si256(_mm256_srli_epi16(b, 4), low);
                let l = _mm256_and_si256(b, low);
                let mut level = _mm256_shuffle_epi8(base, h);
                for o in &offsets {
                    // −1 where the offset is above the low half: that step is not reached.
                    let above = _mm256_cmpgt_epi8(_mm256_shuffle_epi8(*o, h), l);
                    level = _mm256_add_epi8(level, above);
                }
                let up = _mm256_max_epi8(level, zero);
                let down = _mm256_max_epi8(_mm256_sub_epi8(zero, level), zero);
                let o = _mm256_subs_epu8(_mm256_adds_epu8(c, up), down);
                _mm256_storeu_si256(out.as_mut_ptr().add(i).cast(), o);
            }
        }
        for i in whole..n {
            out[i].write(color[i].saturating_add_signed(self.level(random[i])));
        }
    }
}

impl ColourLevels {
    fn new(sigma: f32) -> Self {
        let mut table = [0i16; 256];
        for (i, l) in table.iter_mut().enumerate() {
            *l = (sigma as f64 * normal_quantile((i as f64 + 0.5) / 256.0)).round() as i16;
        }
        let mut steps = Vec::new();
        for i in 1..256 {
            for _ in table[i - 1]..table[i] {
                steps.push(i as u8);
            }
        }
        Self {
            table,
            lowest: table[0],
            nibbles: NibbleLevels::new(&table, &steps),
            steps,
        }
    }

    /// Each channel of `color` with the level of a random byte added, saturating at 0 and 255,
    /// written into `out` (every element of it when it is as long as `color`). The random bytes
    /// are `rng`'s, as one `fill_bytes` of `color`'s length rounded up to whole 64-bit words
    /// would give them: taken block by block (whole words each), so they stay in the cache.
    #[inline(always)]
    fn add(&self, color: &[u8], rng: &mut ChaCha8Rng, out: &mut [MaybeUninit<u8>]) {
        const BLOCK: usize = 4096;
        // A wide σ: the plain lookup is cheaper than that many step counts.
        let wide = self.steps.len() > 32 || self.lowest < -96;
        let mut random = [0u8; BLOCK];
        let mut level = [0i8; BLOCK];
        // The nibble tables where they apply and the CPU has AVX2 (checked once per frame).
        #[cfg(target_arch = "x86_64")]
        let nibbles =
            (self.nibbles.as_ref()).filter(|_| std::arch::is_x86_feature_detected!("avx2"));
        for (os, cs) in out.chunks_mut(BLOCK).zip(color.chunks(BLOCK)) {
            let random = &mut random[..cs.len().next_multiple_of(8)];
            rng.fill_bytes(random);
            if wide {
                for ((o, c), b) in os.iter_mut().zip(cs).zip(random.iter()) {
                    o.write((*c as i16 + self.table[*b as usize]).clamp(0, 255) as u8);
                }
                continue;
            }
            #[cfg(target_arch = "x86_64")]
            if let Some(nibbles) = nibbles {
                // SAFETY: the CPU has AVX2 (checked before the loop).
                unsafe { nibbles.add_avx2(cs, random, os) };
                continue;
            }
            // Levels fit an i8 here (at least −96, at most 32 steps up): 16 channels per vector
            // op.
            let level = &mut level[..cs.len()];
            level.fill(self.lowest as i8);
            for t in &self.steps {
                for (l, b) in level.iter_mut().zip(random.iter()) {
                    *l += (*b >= *t) as i8;
                }
            }
            for ((o, c), l) in os.iter_mut().zip(cs).zip(level.iter()) {
                o.write(c.saturating_add_signed(*l));
            }
        }
    }
}

use crate::render::RenderOutput;

/// Parameters of the sensor model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorNoise {
    /// Whether noise is applied at all (`false` gives the ideal render, still quantised to 1 mm).
    pub enabled: bool,
    /// k in σ(z) = k·z² (m⁻¹).
    pub depth_rms_per_m2: f32,
    /// Depth unit of the z16 stream (m); librealsense's default depth scale is 0.001.
    pub depth_unit: f32,
    /// A neighbour whose ideal depth differs by more than this fraction of the pixel's depth marks
    /// a discontinuity; both sides lose their depth (stereo matching fails there).
    pub edge_relative_jump: f32,
    /// Standard deviation of colour noise, in 8-bit levels.
    pub color_sigma: f32,
}

impl Default for SensorNoise {
    fn default() -> Self {
        Self {
            enabled: true,
            depth_rms_per_m2: 0.01,
            depth_unit: 0.001,
            edge_relative_jump: 0.04,
            color_sigma: 2.0,
        }
    }
}

impl SensorNoise {
    /// The model with noise switched off (quantisation and range still apply).
    pub fn off() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }

    /// The depth RMS the model specifies at distance `z` (m).
    pub fn depth_rms(&self, z: f32) -> f32 {
        self.depth_rms_per_m2 * z * z
    }

    /// Applies the model in place to a rendered frame. `range` is the camera's valid depth range.
    pub fn apply(&self, out: &mut RenderOutput, range: (f32, f32), seed: u64, frame_index: u64) {
        *out = self.noisy(out, range, seed, frame_index);
    }

    /// The sensor's frame `frame_index` seen through the model: [`Self::apply`] to a copy of
    /// `ideal`, written in one pass (the ideal render is read, never copied first).
    pub fn noisy(
        &self,
        ideal: &RenderOutput,
        range: (f32, f32),
        seed: u64,
        frame_index: u64,
    ) -> RenderOutput {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.noisy_avx2(ideal, range, seed, frame_index) };
        }
        self.noisy_portable(ideal, range, seed, frame_index)
    }

    /// [`Self::noisy`] compiled for AVX2: the same operations on wider vectors (no FMA, which
    /// would round differently), so the same frames.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn noisy_avx2(
        &self,
        ideal: &RenderOutput,
        range: (f32, f32),
        seed: u64,
        frame_index: u64,
    ) -> RenderOutput {
        self.noisy_portable(ideal, range, seed, frame_index)
    }

    /// The model's passes, inlined into each of [`Self::noisy`]'s builds.
    #[inline(always)]
    fn noisy_portable(
        &self,
        ideal: &RenderOutput,
        range: (f32, f32),
        seed: u64,
        frame_index: u64,
    ) -> RenderOutput {
        let (w, h) = (ideal.width as usize, ideal.height as usize);
        if !self.enabled || w == 0 || h == 0 || ideal.depth.len() < w * h {
            let mut out = ideal.clone();
            self.finish_depth(&mut out.depth, range);
            return out;
        }
        // The output is written element by element into uninitialised buffers (zeroing them
        // first was a tenth of this model's time).
        let mut depth_out: Vec<f32> = Vec::with_capacity(ideal.depth.len());
        let depth_spare = &mut depth_out.spare_capacity_mut()[..ideal.depth.len()];
        // Depth beyond the image's pixels (a malformed render) is only range-checked.
        for (o, z) in depth_spare[w * h..].iter_mut().zip(&ideal.depth[w * h..]) {
            o.write(self.finish(*z, range));
        }
        let mut normal = ChaCha8Rng::seed_from_u64(seed);
        normal.set_stream(frame_index);
        let e = self.edge_relative_jump;
        let k = self.depth_rms_per_m2;
        // A neighbour across a jump (or missing: the background) marks a discontinuity. Out of
        // the image a pixel is its own neighbour, which never jumps. `|`, not `||`: no branches.
        let jump = |a: f32, b: f32| (a - b).abs() > e * a.max(b);
        // Whether a pixel keeps its depth (and takes a draw): drawn (not `z <= 0`, so a NaN does
        // too, and is dropped by the range check) and not at a discontinuity.
        let keeps = |z: f32, l: f32, r: f32, a: f32, b: f32| {
            (z > 0.0 || z.is_nan()) & !(jump(z, l) | jump(z, r) | jump(z, a) | jump(z, b))
        };
        // Row by row: first the discontinuity test over the row (no index arithmetic in the inner
        // loop, so it vectorises), then the draws in pixel order, then the arithmetic.
        let mut keep = vec![false; w];
        let mut draws = vec![0.0f32; w];
        // Depth draws: the 16-bit parts of the generator's words not used yet (`bits[used..]`).
        let (mut bits, mut used) = (Vec::<u16>::with_capacity(w + 8), 0usize);
        let mut word_bytes = vec![0u8; 2 * w + 8];
        let table = normal_table();
        let depth = &ideal.depth[..w * h];
        let last = w - 1;
        for (y, row_out) in depth_spare[..w * h].chunks_exact_mut(w).enumerate() {
            let row = |y: usize| &depth[y * w..(y + 1) * w];
            let (here, above, below) = (row(y), row(y.saturating_sub(1)), row((y + 1).min(h - 1)));
            keep[0] = keeps(here[0], here[0], here[1.min(last)], above[0], below[0]);
            if w > 1 {
                keep[last] = keeps(
                    here[last],
                    here[last - 1],
                    here[last],
                    above[last],
                    below[last],
                );
            }
            if w > 2 {
                let inner = keep[1..last]
                    .iter_mut()
                    .zip(here.windows(3))
                    .zip(above[1..last].iter().zip(&below[1..last]));
                for ((o, lzr), (a, b)) in inner {
                    *o = keeps(lzr[1], lzr[0], lzr[2], *a, *b);
                }
            }
            // The draws, in pixel order, for the pixels that keep their depth: 16 bits each of
            // the generator's words, lowest first. The fewest new words that cover the row are
            // drawn at once: `fill_bytes` gives the bytes of the words `next_u64` would give, in
            // order, and a word's 16-bit parts from the lowest up are its bytes read in
            // little-endian pairs...
            let kept = keep.iter().filter(|k| **k).count();
            if bits.len() - used < kept {
                bits.drain(..used);
                used = 0;
                let words = (kept - bits.len()).div_ceil(4);
                let bytes = &mut word_bytes[..8 * words];
                normal.fill_bytes(bytes);
                bits.extend(
                    bytes
                        .chunks_exact(2)
                        .map(|b| u16::from_le_bytes([b[0], b[1]])),
                );
            }
            if kept > 0 {
                // 32 pixels at a time: where all keep their depth, the next 32 draws in a row
                // (table lookups that vectorise); elsewhere branch-free, a pixel that does not
                // keep its depth reading the next pixel's draw (or the last one) and not
                // advancing. A draw of a pixel that does not keep its depth is never used.
                let mut j = used;
                let top = bits.len() - 1;
                for (ns, ks) in draws.chunks_mut(32).zip(keep.chunks(32)) {
                    if ks.iter().all(|k| *k) {
                        for (n, b) in ns.iter_mut().zip(&bits[j..j + ks.len()]) {
                            *n = table[*b as usize];
                        }
                        j += ks.len();
                    } else {
                        for (n, kept) in ns.iter_mut().zip(ks) {
                            *n = table[bits[j.min(top)] as usize];
                            j += *kept as usize;
                        }
                    }
                }
                used = j;
            }
            // ... and the arithmetic, without branches (this vectorises).
            let n = row_out.len();
            let (zs, ks, ns) = (&here[..n], &keep[..n], &draws[..n]);
            for x in 0..n {
                let z = zs[x];
                let noisy = z + ns[x] * (k * z * z);
                let dropped = if z <= 0.0 { z } else { 0.0 };
                row_out[x].write(self.finish(if ks[x] { noisy } else { dropped }, range));
            }
        }
        // Colour: a fresh 64-bit word per 8 channels (its bytes from the lowest up); the depth's
        // last word's unused parts are dropped. (`fill_bytes` gives the bytes of those words, in
        // that order, in bulk; `add` takes them a block at a time.)
        let mut rng = normal;
        let n = ideal.color.len();
        let mut color_out: Vec<u8> = Vec::with_capacity(n);
        ColourLevels::new(self.color_sigma).add(
            &ideal.color,
            &mut rng,
            &mut color_out.spare_capacity_mut()[..n],
        );
        // SAFETY: every element below each length was written: the depth's rows cover its first
        // w·h elements and the loop before them the rest; `add` writes all of the colour's `n`.
        unsafe {
            depth_out.set_len(ideal.depth.len());
            color_out.set_len(n);
        }
        RenderOutput {
            width: ideal.width,
            height: ideal.height,
            color: color_out,
            depth: depth_out,
            ids: ideal.ids.clone(),
        }
    }

    /// The range check and the z16 quantisation of one depth (0 = invalid).
    #[inline(always)]
    fn finish(&self, z: f32, range: (f32, f32)) -> f32 {
        let q = z / self.depth_unit + 0.5;
        // `(q as u32) as f32` (for z > 0, adding ½ and truncating is `round`, half away from
        // zero, without a libm call) in operations that vectorise (a saturating float-to-int cast
        // does not): below 2²³ the floor, from adding and taking away 2²³ (rounding to the
        // nearest whole number) and stepping down where that went up; above it an f32 is whole
        // already, and from 2³² on the u32 saturates at 2³² as an f32; at or below 0, 0.
        const TWO_23: f32 = 8388608.0;
        let nearest = (q + TWO_23) - TWO_23;
        let floor = if nearest > q { nearest - 1.0 } else { nearest };
        let whole = if q <= 0.0 {
            0.0
        } else if q < TWO_23 {
            floor
        } else {
            q.min(4294967296.0)
        };
        let valid = z >= range.0 && z <= range.1 && z.is_finite();
        if valid { whole * self.depth_unit } else { 0.0 }
    }

    /// The range check and the z16 quantisation of a whole image.
    fn finish_depth(&self, depth: &mut [f32], range: (f32, f32)) {
        for z in depth.iter_mut() {
            *z = self.finish(*z, range);
        }
    }
}

/// Converts metres to z16 (units of `unit`, 0 = invalid, saturating at 65535).
pub fn to_z16(depth: &[f32], unit: f32) -> Vec<u16> {
    depth
        .iter()
        .map(|z| {
            if *z > 0.0 && z.is_finite() {
                (z / unit).round().min(65535.0) as u16
            } else {
                0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(z: f32, w: u32, h: u32) -> RenderOutput {
        RenderOutput {
            width: w,
            height: h,
            color: vec![128; (w * h * 3) as usize],
            depth: vec![z; (w * h) as usize],
            ids: vec![1; (w * h) as usize],
        }
    }

    #[test]
    fn off_only_quantises_and_clips_range() {
        let mut o = flat(1.23456, 4, 4);
        o.depth[3] = 12.0;
        o.depth[5] = 0.05;
        SensorNoise::off().apply(&mut o, (0.1, 10.0), 1, 0);
        assert_eq!(o.depth[0], (1235.0f32) * 0.001);
        assert_eq!(o.depth[3], 0.0);
        assert_eq!(o.depth[5], 0.0);
        assert!(o.color.iter().all(|c| *c == 128));
        assert_eq!(to_z16(&o.depth, 0.001)[0], 1235);
        assert_eq!(to_z16(&o.depth, 0.001)[3], 0);
    }

    #[test]
    fn discontinuities_lose_depth() {
        let mut o = flat(1.0, 6, 1);
        for z in &mut o.depth[3..] {
            *z = 2.0;
        }
        SensorNoise::default().apply(&mut o, (0.1, 10.0), 1, 0);
        assert_eq!(o.depth[2], 0.0);
        assert_eq!(o.depth[3], 0.0);
        assert!(o.depth[0] > 0.9 && o.depth[5] > 1.8);
    }

    #[test]
    fn the_quantile_table_is_a_standard_normal() {
        // Reference quantiles (scipy.stats.norm.ppf).
        for (p, z) in [
            (0.5, 0.0),
            (0.975, 1.959963984540054),
            (0.841344746068543, 1.0),
            (0.001, -3.090232306167813),
            (1e-5, -4.264890793922825),
        ] {
            assert!((normal_quantile(p) - z).abs() < 1e-8, "Φ⁻¹({p})");
        }
        let t = normal_table();
        let n = t.len() as f64;
        let mean = t.iter().map(|x| *x as f64).sum::<f64>() / n;
        let var = t.iter().map(|x| (*x as f64).powi(2)).sum::<f64>() / n;
        assert!(
            mean.abs() < 1e-6 && (var - 1.0).abs() < 2e-4,
            "{mean} {var}"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut g = Normals::new(&mut rng);
        let draws: Vec<f64> = (0..400_000).map(|_| g.next() as f64).collect();
        let share = draws.iter().filter(|x| x.abs() < 1.0).count() as f64 / draws.len() as f64;
        assert!((share - 0.682689).abs() < 0.003, "{share}");
    }

    #[test]
    fn same_seed_same_noise_other_frame_other_noise() {
        let run = |seed, frame| {
            let mut o = flat(1.5, 16, 16);
            SensorNoise::default().apply(&mut o, (0.1, 10.0), seed, frame);
            o
        };
        assert_eq!(run(3, 7), run(3, 7));
        assert_ne!(run(3, 7), run(3, 8));
        assert_ne!(run(3, 7), run(4, 7));
    }

    /// Pearson correlation of two equally long series.
    fn correlation(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
        let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
        cov / (va * vb).sqrt()
    }

    #[test]
    fn the_depth_noise_has_the_specified_rms_and_is_white_over_frames() {
        let (w, h, z) = (64u32, 48u32, 2.0f32);
        let model = SensorNoise {
            depth_unit: 1e-6,
            ..SensorNoise::default()
        };
        let frames: Vec<Vec<f64>> = (0..40)
            .map(|f| {
                let mut o = flat(z, w, h);
                model.apply(&mut o, (0.1, 10.0), 11, f);
                o.depth.iter().map(|d| (*d - z) as f64).collect()
            })
            .collect();
        let all: Vec<f64> = frames.iter().flatten().copied().collect();
        let rms = (all.iter().map(|e| e * e).sum::<f64>() / all.len() as f64).sqrt();
        let want = model.depth_rms(z) as f64;
        assert!(
            (rms / want - 1.0).abs() < 0.02,
            "rms {rms}, specified {want}"
        );
        // The same pixel in consecutive frames, and neighbouring pixels in one frame: uncorrelated.
        for f in 0..39 {
            let r = correlation(&frames[f], &frames[f + 1]);
            assert!(r.abs() < 0.06, "frames {f} and {}: {r}", f + 1);
        }
        let f = &frames[0];
        let r = correlation(&f[..f.len() - 1], &f[1..]);
        assert!(r.abs() < 0.06, "neighbours: {r}");
        // A pixel's noise averaged over the frames shrinks like white noise's (1/√40).
        let mean_rms = ((0..f.len())
            .map(|p| (frames.iter().map(|fr| fr[p]).sum::<f64>() / 40.0).powi(2))
            .sum::<f64>()
            / f.len() as f64)
            .sqrt();
        assert!(
            (mean_rms / (want / 40f64.sqrt()) - 1.0).abs() < 0.1,
            "per-pixel mean over 40 frames: rms {mean_rms}"
        );
    }

    #[test]
    fn colour_noise_has_the_specified_sigma() {
        let mut o = flat(1.0, 200, 200);
        let model = SensorNoise::default();
        model.apply(&mut o, (0.1, 10.0), 2, 3);
        let n = o.color.len() as f64;
        let var = o
            .color
            .iter()
            .map(|c| (*c as f64 - 128.0).powi(2))
            .sum::<f64>()
            / n;
        // Rounding to whole levels adds 1/12 to the variance.
        let want = (model.color_sigma as f64).powi(2) + 1.0 / 12.0;
        assert!(
            (var / want - 1.0).abs() < 0.05,
            "variance {var}, about {want}"
        );
    }

    /// The model as first written, one pixel at a time (the vectorised passes must draw the same
    /// numbers in the same order).
    fn reference_apply(
        model: &SensorNoise,
        out: &mut RenderOutput,
        range: (f32, f32),
        seed: u64,
        frame_index: u64,
    ) {
        let this = model;
        let (w, h) = (out.width as usize, out.height as usize);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(frame_index);
        if this.enabled {
            let mut normal = Normals::new(&mut rng);
            let ideal = out.depth.clone();
            let jump = |a: f32, b: f32| (a - b).abs() > this.edge_relative_jump * a.max(b);
            // Row by row over slices (the neighbours' bounds checked once per row, not per pixel).
            for (y, row_out) in out.depth.chunks_exact_mut(w).enumerate().take(h) {
                let row = &ideal[y * w..(y + 1) * w];
                let up = (y > 0).then(|| &ideal[(y - 1) * w..y * w]);
                let down = (y + 1 < h).then(|| &ideal[(y + 1) * w..(y + 2) * w]);
                for x in 0..w {
                    let z = row[x];
                    if z <= 0.0 {
                        continue;
                    }
                    let edge = (x > 0 && jump(z, row[x - 1]))
                        || (x + 1 < w && jump(z, row[x + 1]))
                        || up.is_some_and(|r| jump(z, r[x]))
                        || down.is_some_and(|r| jump(z, r[x]));
                    row_out[x] = if edge {
                        0.0
                    } else {
                        z + normal.next() * this.depth_rms(z)
                    };
                }
            }
            // Colour noise rounds to whole levels, so it is drawn whole: 8 draws per 64-bit word
            // from a 256-entry table of round(σ·Φ⁻¹((i + ½) / 256)) (tails to ±2.7σ).
            let levels: Vec<i16> = (0..256)
                .map(|i| {
                    (this.color_sigma as f64 * normal_quantile((i as f64 + 0.5) / 256.0)).round()
                        as i16
                })
                .collect();
            let rng = normal.rng;
            for chunk in out.color.chunks_mut(8) {
                let mut word = rng.next_u64();
                for c in chunk {
                    let n = levels[(word & 0xff) as usize];
                    word >>= 8;
                    *c = (*c as i16 + n).clamp(0, 255) as u8;
                }
            }
        }
        for z in out.depth.iter_mut() {
            *z = if *z < range.0 || *z > range.1 || !z.is_finite() {
                0.0
            } else {
                // z > 0 here, so adding ½ and truncating is `round` (half away from zero) without
                // a libm call per pixel.
                ((*z / this.depth_unit + 0.5) as u32) as f32 * this.depth_unit
            };
        }
    }

    #[test]
    fn the_quantisation_is_the_u32_rounding_it_replaces() {
        let model = SensorNoise::default();
        let range = (-5.0, 1e12);
        let reference = |z: f32| {
            if z < range.0 || z > range.1 || !z.is_finite() {
                0.0
            } else {
                ((z / model.depth_unit + 0.5) as u32) as f32 * model.depth_unit
            }
        };
        let mut zs: Vec<f32> = vec![0.0, -0.0, -1e-3, -0.7e-3, -0.2e-3, 1e-40, 4e9, 5e9, 1e11];
        // Halfway and nearly halfway between millimetres, and the neighbouring floats.
        for n in (0..20_000).step_by(7) {
            let z = (n as f32 + 0.5) * model.depth_unit;
            zs.extend([
                z,
                f32::from_bits(z.to_bits() + 1),
                f32::from_bits(z.to_bits() - 1),
            ]);
        }
        for z in zs {
            assert_eq!(
                model.finish(z, range).to_bits(),
                reference(z).to_bits(),
                "z = {z:e}"
            );
        }
    }

    #[test]
    fn nibble_levels_are_the_table() {
        // Every byte's level by the nibble tables, scalar and 32 at a time (and the last few
        // alone), against the table, for the σ where the tables apply; and the σ where they don't.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (mut used, mut refused) = (0, 0);
        for k in 0..60 {
            let sigma = k as f32 * 0.25;
            let levels = ColourLevels::new(sigma);
            let Some(nibbles) = levels.nibbles else {
                refused += 1;
                continue;
            };
            used += 1;
            for b in 0..=255u8 {
                assert_eq!(
                    nibbles.level(b) as i16,
                    levels.table[b as usize],
                    "σ {sigma}, {b}"
                );
            }
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let n = 32 * 9 + 7;
                let mut color = vec![0u8; n];
                let mut random = vec![0u8; n];
                rng.fill_bytes(&mut color);
                rng.fill_bytes(&mut random);
                // Levels at the ends of the range too.
                color[..8].copy_from_slice(&[0, 1, 2, 255, 254, 253, 0, 255]);
                let mut out = vec![MaybeUninit::new(0u8); n];
                // SAFETY: the CPU has AVX2 (checked just above).
                unsafe { nibbles.add_avx2(&color, &random, &mut out) };
                for i in 0..n {
                    let want = (color[i] as i16 + levels.table[random[i] as usize]).clamp(0, 255);
                    // SAFETY: `out` was initialised whole.
                    assert_eq!(
                        unsafe { out[i].assume_init() } as i16,
                        want,
                        "σ {sigma}, {i}"
                    );
                }
            }
        }
        // σ = 2 (the default) and the small ones use the tables; wide ones do not.
        assert!(ColourLevels::new(2.0).nibbles.is_some());
        assert!(used > 5 && refused > 5, "{used} {refused}");
    }

    #[test]
    fn the_vectorised_model_gives_the_per_pixel_loops_frames() {
        use rand::RngExt;
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        for case in 0..60 {
            // Up to 3 × 129 × 59 colour bytes: several of the colour's blocks of random bytes.
            let (w, h) = (rng.random_range(1..130u32), rng.random_range(1..60u32));
            let n = (w * h) as usize;
            // Flat patches, jumps, background, out-of-range and non-finite depths.
            let depth: Vec<f32> = (0..n)
                .map(|_| match rng.random_range(0..12) {
                    0 => 0.0,
                    1 => f32::NAN,
                    2 => 12.0,
                    3 => -1.0,
                    4 => f32::INFINITY,
                    5..=7 => 1.0 + rng.random_range(0.0..0.01),
                    _ => 2.5 + rng.random_range(0.0..0.02),
                })
                .collect();
            let color: Vec<u8> = (0..n * 3).map(|_| rng.random()).collect();
            let frame = RenderOutput {
                width: w,
                height: h,
                color,
                depth,
                ids: vec![1; n],
            };
            let sigma = [2.0, 0.0, 7.5, 40.0][case % 4];
            let model = SensorNoise {
                color_sigma: sigma,
                ..SensorNoise::default()
            };
            // A fine depth unit too, so that the values before quantisation are compared.
            let fine = SensorNoise {
                depth_unit: 1e-9,
                ..model
            };
            for model in [model, fine, SensorNoise::off()] {
                let (mut a, mut b) = (frame.clone(), frame.clone());
                model.apply(&mut a, (0.1, 10.0), case as u64, 3);
                reference_apply(&model, &mut b, (0.1, 10.0), case as u64, 3);
                assert_eq!(a.color, b.color, "case {case} ({w}x{h}, σ {sigma})");
                let bits = |d: &[f32]| d.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a.depth), bits(&b.depth), "case {case} ({w}x{h})");
                // The build for any CPU (`apply` takes the AVX2 one where there is AVX2).
                let c = model.noisy_portable(&frame, (0.1, 10.0), case as u64, 3);
                assert_eq!(c.color, b.color, "portable, case {case}");
                assert_eq!(bits(&c.depth), bits(&b.depth), "portable, case {case}");
            }
        }
    }
}
