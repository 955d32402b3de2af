//! Binary morphology with MATLAB `bwmorph` semantics: thinning, erosion,
//! dilation, opening and bridging (thesis sections 3.2 and 3.5).
//!
//! # Orientation
//! MATLAB applies `bwmorph` to a matrix as it is displayed: row 1 on top.
//! Thinning is not symmetric under a vertical flip (its two subiterations
//! favour the south-east and north-west sides), so arcmap works on pictures
//! with row 0 = the TOP row ([`BinaryImage`], [`BitImage`]), and converts
//! from and to grids (row 0 = the bottom) with a vertical flip
//! ([`BinaryImage::from_map`], [`BinaryImage::to_map`]). A grid thinned by
//! arcmap then equals the same picture thinned by MATLAB.
//!
//! # Operations and their border rules
//! - `thin` (`bwmorph(BW,'thin',n)`): the two-subiteration parallel thinning
//!   of Guo and Hall (Comm. ACM 32(3), 1989) as described by Lam, Lee and
//!   Suen (IEEE PAMI 14(9), 1992, p. 879), which MATLAB cites. With the
//!   neighbours `x1..x8` counter-clockwise from east (`x1` E, `x2` NE, `x3` N,
//!   `x4` NW, `x5` W, `x6` SW, `x7` S, `x8` SE), a pixel is deleted in the
//!   first subiteration when G1 (exactly one `b_i = !x_{2i-1} & (x_{2i} |
//!   x_{2i+1})`), G2 (`2 <= min(n1, n2) <= 3` with `n1 = sum x_{2k-1} |
//!   x_{2k}`, `n2 = sum x_{2k} | x_{2k+1}`) and G3 (`(x2 | x3 | !x8) & x1 ==
//!   0`) hold, and in the second when G1, G2 and G3' (`(x6 | x7 | !x4) & x5
//!   == 0`) hold. One iteration is both subiterations; iterating stops
//!   early when an iteration deletes nothing (MATLAB's `isequal(last, c)`),
//!   and `None` iterates to convergence (MATLAB's `Inf`). Pixels outside the
//!   picture are 0 (MATLAB's `bwlookup` pads with zeros). scikit-image's
//!   `skimage.morphology.thin` implements the same algorithm; fixtures of
//!   its results are checked in `tests/morphology_skimage.rs`.
//! - `dilate`, `erode` (`bwmorph(BW,'dilate'|'erode')`): the 3 x 3 square
//!   `ones(3)`. As in MATLAB's `imdilate`/`imerode`, pixels outside the
//!   picture count as 0 for dilation and as 1 for erosion, so erosion does
//!   not eat the picture's border and `erode(A) == !dilate(!A)` exactly.
//! - `open` (`bwmorph(BW,'open')`): erosion, then dilation.
//! - `bridge` (`bwmorph(BW,'bridge')`): a 0 pixel becomes 1 when it has two
//!   nonzero neighbours that are not connected. The exact pattern set is
//!   the one of Pratt's *Digital Image Processing* that Octave's image
//!   package uses for MATLAB compatibility: 119 of the 256 neighbourhoods
//!   of a 0 pixel. In particular two opposite 4-neighbours are bridged, and
//!   two corners on one side (e.g. NW and NE only) are not. Outside is 0.
//!
//! # Speed
//! Pictures are processed as rows of 64-pixel words ([`BitImage`]); every
//! rule above is a handful of bitwise operations on the eight shifted
//! neighbour words, so 64 pixels are decided at once and all-zero words are
//! skipped; rows run in parallel with rayon on pictures of at least
//! [`PARALLEL_WORDS`] words. The result does not depend on the number of
//! threads: each pass reads only the previous picture.

use crate::grid::GridSpec;
use crate::map::{BinaryMap, Map, Occupancy};
use crate::votes::VoteGrid;
use rayon::prelude::*;

/// A binary picture, row-major, row 0 = the TOP row (as MATLAB displays a
/// matrix). `pixels[row * width + col]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BinaryImage {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Pixels, row-major from the top row.
    pub pixels: Vec<bool>,
}

impl BinaryImage {
    /// An all-zero picture.
    pub fn new(width: usize, height: usize) -> BinaryImage {
        BinaryImage {
            width,
            height,
            pixels: vec![false; width * height],
        }
    }

    /// The picture of a map: occupied cells (value above 0) are 1, and the
    /// grid's top row (highest row index) becomes row 0.
    pub fn from_map<T: Occupancy>(map: &Map<T>) -> BinaryImage {
        let (w, h) = (map.spec.width, map.spec.height);
        let mut pixels = Vec::with_capacity(w * h);
        for r in 0..h {
            let row = &map.values[(h - 1 - r) * w..(h - r) * w];
            pixels.extend(row.iter().map(|&v| v.is_occupied()));
        }
        BinaryImage {
            width: w,
            height: h,
            pixels,
        }
    }

    /// The picture of a vote grid's arc map: cells with a vote are 1
    /// (MATLAB's `logical(sign(base))`), flipped as in [`BinaryImage::from_map`].
    pub fn from_votes(votes: &VoteGrid) -> BinaryImage {
        let (w, h) = (votes.spec.width, votes.spec.height);
        let mut pixels = Vec::with_capacity(w * h);
        for r in 0..h {
            let row = &votes.votes[(h - 1 - r) * w..(h - r) * w];
            pixels.extend(row.iter().map(|&v| v > 0));
        }
        BinaryImage {
            width: w,
            height: h,
            pixels,
        }
    }

    /// The binary map of this picture on `spec`, flipped back (row 0 of the
    /// picture becomes the grid's top row). `spec` should have the picture's
    /// size; if it does not, the picture is aligned at the grid's top-left
    /// and cells outside it are empty.
    pub fn to_map(&self, spec: GridSpec) -> BinaryMap {
        let mut map = BinaryMap::empty(spec);
        let w = self.width.min(spec.width);
        for r in 0..self.height.min(spec.height) {
            let dst = (spec.height - 1 - r) * spec.width;
            let src = &self.pixels[r * self.width..r * self.width + w];
            for (o, &p) in map.values[dst..dst + w].iter_mut().zip(src) {
                *o = u8::from(p);
            }
        }
        map
    }

    /// A picture from text rows: `#` or `1` is 1, anything else 0; blank
    /// lines and surrounding spaces are ignored. Rows shorter than the
    /// longest are padded with 0. For tests, fixtures and doc examples.
    ///
    /// ```
    /// use arcmap_core::morphology::BinaryImage;
    /// let img = BinaryImage::from_text("
    ///     .#.
    ///     ###
    /// ");
    /// assert_eq!((img.width, img.height), (3, 2));
    /// assert!(img.get(0, 1) && !img.get(0, 0));
    /// ```
    pub fn from_text(text: &str) -> BinaryImage {
        let rows: Vec<&str> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        let width = rows.iter().map(|r| r.chars().count()).max().unwrap_or(0);
        let mut img = BinaryImage::new(width, rows.len());
        for (r, line) in rows.iter().enumerate() {
            for (c, ch) in line.chars().enumerate() {
                img.pixels[r * width + c] = ch == '#' || ch == '1';
            }
        }
        img
    }

    /// The picture as text rows of `#` and `.`, one line per row.
    pub fn to_text(&self) -> String {
        let mut s = String::with_capacity((self.width + 1) * self.height);
        for r in 0..self.height {
            for c in 0..self.width {
                s.push(if self.get(r, c) { '#' } else { '.' });
            }
            s.push('\n');
        }
        s
    }

    /// Pixel at `(row, col)` (row 0 on top); 0 outside the picture.
    #[inline]
    pub fn get(&self, row: usize, col: usize) -> bool {
        row < self.height && col < self.width && self.pixels[row * self.width + col]
    }

    /// Number of 1 pixels.
    pub fn count_ones(&self) -> usize {
        self.pixels.iter().filter(|&&p| p).count()
    }
}

/// A binary picture packed 64 pixels to a word, row 0 on top: bit `j` of
/// word `k` of a row is column `64 k + j`. Bits past the last column are
/// always 0. This is the working form of every operation here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BitImage {
    width: usize,
    height: usize,
    words_per_row: usize,
    words: Vec<u64>,
}

impl BitImage {
    /// An all-zero picture.
    pub fn new(width: usize, height: usize) -> BitImage {
        let words_per_row = width.div_ceil(64);
        BitImage {
            width,
            height,
            words_per_row,
            words: vec![0; words_per_row * height],
        }
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Packs a [`BinaryImage`].
    pub fn from_binary(img: &BinaryImage) -> BitImage {
        let mut out = BitImage::new(img.width, img.height);
        if img.width == 0 {
            return out;
        }
        for (r, row) in img.pixels.chunks_exact(img.width).enumerate() {
            let dst = &mut out.words[r * out.words_per_row..(r + 1) * out.words_per_row];
            for (word, chunk) in dst.iter_mut().zip(row.chunks(64)) {
                *word = pack(chunk.iter().copied());
            }
        }
        out
    }

    /// The vote grid's arc map (cells with a vote), flipped to picture
    /// orientation, packed directly (no `bool` picture in between).
    pub fn from_votes(votes: &VoteGrid) -> BitImage {
        let (w, h) = (votes.spec.width, votes.spec.height);
        let mut out = BitImage::new(w, h);
        let wpr = out.words_per_row;
        let parallel = out.words.len() >= PARALLEL_WORDS;
        for_each_row(&mut out.words, wpr, parallel, |r, dst| {
            let row = &votes.votes[(h - 1 - r) * w..(h - r) * w];
            for (word, chunk) in dst.iter_mut().zip(row.chunks(64)) {
                // Arc maps are sparse: test a whole chunk first (vectorised).
                if chunk.iter().fold(0u16, |a, &v| a | v) != 0 {
                    *word = pack(chunk.iter().map(|&v| v > 0));
                }
            }
        });
        out
    }

    /// A map's occupied cells, flipped to picture orientation.
    pub fn from_map<T: Occupancy>(map: &Map<T>) -> BitImage {
        let (w, h) = (map.spec.width, map.spec.height);
        let mut out = BitImage::new(w, h);
        let wpr = out.words_per_row;
        let parallel = out.words.len() >= PARALLEL_WORDS;
        for_each_row(&mut out.words, wpr, parallel, |r, dst| {
            let row = &map.values[(h - 1 - r) * w..(h - r) * w];
            for (word, chunk) in dst.iter_mut().zip(row.chunks(64)) {
                // Sparse maps: test a whole chunk first (branch-free, so
                // the compiler can vectorise it).
                if chunk.iter().fold(false, |a, &v| a | v.is_occupied()) {
                    *word = pack(chunk.iter().map(|&v| v.is_occupied()));
                }
            }
        });
        out
    }

    /// Unpacks into a [`BinaryImage`].
    pub fn to_binary(&self) -> BinaryImage {
        let mut img = BinaryImage::new(self.width, self.height);
        if self.width == 0 {
            return img;
        }
        for (r, row) in img.pixels.chunks_exact_mut(self.width).enumerate() {
            for (c, p) in row.iter_mut().enumerate() {
                *p = self.words[r * self.words_per_row + c / 64] >> (c % 64) & 1 == 1;
            }
        }
        img
    }

    /// The binary map of this picture on `spec` (flipped back to grid rows).
    /// `spec` should have the picture's size; otherwise the picture is
    /// aligned at the grid's top-left and cells outside it are empty.
    pub fn to_map(&self, spec: GridSpec) -> BinaryMap {
        let mut values = vec![0u8; spec.len()];
        let w = self.width.min(spec.width);
        let h = self.height.min(spec.height);
        let parallel = self.words.len() >= PARALLEL_WORDS;
        for_each_row(&mut values, spec.width, parallel, |grid_row, dst| {
            let r = spec.height - 1 - grid_row; // picture row
            if r >= h {
                return;
            }
            let src = &self.words[r * self.words_per_row..(r + 1) * self.words_per_row];
            // Only set bits are visited: the map starts at zero.
            for (k, &word) in src.iter().enumerate() {
                let mut bits = word;
                while bits != 0 {
                    let c = k * 64 + bits.trailing_zeros() as usize;
                    if c < w {
                        dst[c] = 1;
                    }
                    bits &= bits - 1;
                }
            }
        });
        BinaryMap { spec, values }
    }

    /// Pixel at `(row, col)` (row 0 on top); 0 outside the picture.
    #[inline]
    pub fn get(&self, row: usize, col: usize) -> bool {
        row < self.height
            && col < self.width
            && self.words[row * self.words_per_row + col / 64] >> (col % 64) & 1 == 1
    }

    /// Sets pixel `(row, col)`; ignored outside the picture.
    pub fn set(&mut self, row: usize, col: usize, value: bool) {
        if row < self.height && col < self.width {
            let w = &mut self.words[row * self.words_per_row + col / 64];
            let bit = 1u64 << (col % 64);
            if value {
                *w |= bit
            } else {
                *w &= !bit
            }
        }
    }

    /// Number of 1 pixels.
    pub fn count_ones(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Mask of the valid bits of a row's last word.
    fn last_mask(&self) -> u64 {
        match self.width % 64 {
            0 => u64::MAX,
            n => (1u64 << n) - 1,
        }
    }

    fn row(&self, r: usize) -> &[u64] {
        &self.words[r * self.words_per_row..(r + 1) * self.words_per_row]
    }

    /// Applies `f(up, mid, down, out)` to every row into `out` (resized to
    /// this picture), rows outside the picture being zero; the last-word
    /// mask is applied afterwards. Rows run in parallel on large pictures.
    /// Returns whether `f` reported any change.
    fn map_rows_into<F>(&self, out: &mut BitImage, f: F) -> bool
    where
        F: Fn(&[u64], &[u64], &[u64], &mut [u64]) -> bool + Sync,
    {
        out.width = self.width;
        out.height = self.height;
        out.words_per_row = self.words_per_row;
        out.words.resize(self.words.len(), 0);
        if self.words_per_row == 0 || self.height == 0 {
            return false;
        }
        let zeros = vec![0u64; self.words_per_row];
        let mask = self.last_mask();
        let wpr = self.words_per_row;
        let h = self.height;
        let row_fn = |r: usize, dst: &mut [u64]| {
            let up = if r > 0 { self.row(r - 1) } else { &zeros };
            let down = if r + 1 < h { self.row(r + 1) } else { &zeros };
            let ch = f(up, self.row(r), down, dst);
            dst[wpr - 1] &= mask;
            ch
        };
        if self.words.len() >= PARALLEL_WORDS {
            out.words
                .par_chunks_mut(wpr)
                .with_min_len(8)
                .enumerate()
                .map(|(r, dst)| row_fn(r, dst))
                .reduce(|| false, |a, b| a || b)
        } else {
            let mut changed = false;
            for (r, dst) in out.words.chunks_mut(wpr).enumerate() {
                changed |= row_fn(r, dst);
            }
            changed
        }
    }

    /// [`BitImage::map_rows_into`] a new picture.
    fn map_rows<F>(&self, f: F) -> (BitImage, bool)
    where
        F: Fn(&[u64], &[u64], &[u64], &mut [u64]) -> bool + Sync,
    {
        let mut out = BitImage::new(0, 0);
        let changed = self.map_rows_into(&mut out, f);
        (out, changed)
    }

    /// The complement (bits past the last column stay 0).
    pub fn not(&self) -> BitImage {
        let mut out = self.clone();
        let mask = self.last_mask();
        let wpr = self.words_per_row;
        for (i, w) in out.words.iter_mut().enumerate() {
            *w = !*w;
            if i % wpr == wpr - 1 {
                *w &= mask;
            }
        }
        out
    }

    /// Dilation by the 3 x 3 square; outside pixels are 0.
    pub fn dilate(&self) -> BitImage {
        self.map_rows(|up, mid, down, out| {
            for (k, o) in out.iter_mut().enumerate() {
                *o = spread(up, k) | spread(mid, k) | spread(down, k);
            }
            false
        })
        .0
    }

    /// Erosion by the 3 x 3 square; outside pixels are 1, so this is
    /// exactly `!dilate(!self)`.
    pub fn erode(&self) -> BitImage {
        self.not().dilate().not()
    }

    /// Opening: erosion, then dilation.
    pub fn open(&self) -> BitImage {
        self.erode().dilate()
    }

    /// One `bwmorph(BW,'bridge')` pass (see the module docs).
    pub fn bridge(&self) -> BitImage {
        self.map_rows(|up, mid, down, out| {
            for (k, o) in out.iter_mut().enumerate() {
                let n = Neighbours::at(up, mid, down, k);
                let any = n.e | n.ne | n.n | n.nw | n.w | n.sw | n.s | n.se;
                // A 0 pixel with no neighbours stays 0: skip the rules.
                *o = if any == 0 {
                    mid[k]
                } else {
                    mid[k] | bridge_word(&n)
                };
            }
            false
        })
        .0
    }

    /// One thinning subiteration into `out`; returns whether a pixel was
    /// deleted.
    fn thin_subiteration(&self, second: bool, out: &mut BitImage) -> bool {
        self.map_rows_into(out, |up, mid, down, out| {
            let mut changed = false;
            for (k, o) in out.iter_mut().enumerate() {
                let m = mid[k];
                if m == 0 {
                    *o = 0;
                    continue;
                }
                let n = Neighbours::at(up, mid, down, k);
                let del = m & thin_deletable(&n, second);
                *o = m & !del;
                changed |= del != 0;
            }
            changed
        })
    }

    /// `bwmorph(BW,'thin',n)`: at most `max_iterations` iterations (`None`:
    /// until nothing changes), each the two subiterations; stops early when
    /// an iteration deletes nothing.
    pub fn thin(&self, max_iterations: Option<u32>) -> BitImage {
        let mut img = self.clone();
        let mut half = BitImage::new(0, 0); // reused between subiterations
        let mut done = 0u32;
        while max_iterations.is_none_or(|n| done < n) {
            let ch1 = img.thin_subiteration(false, &mut half);
            let ch2 = half.thin_subiteration(true, &mut img);
            done += 1;
            if !(ch1 || ch2) {
                break;
            }
        }
        img
    }
}

/// Pictures of at least this many words (2^15 words, 2 Mpixel) are
/// processed with rows in parallel; smaller ones (the thesis's rooms: about
/// 10 000 words) take tens of microseconds per pass, less than waking the
/// thread pool costs on a busy machine.
pub const PARALLEL_WORDS: usize = 1 << 15;

/// Runs `f(row_index, row)` over the rows of `data`, in parallel or not.
fn for_each_row<T: Send, F>(data: &mut [T], row_len: usize, parallel: bool, f: F)
where
    F: Fn(usize, &mut [T]) + Sync,
{
    if row_len == 0 {
        return;
    }
    if parallel {
        data.par_chunks_mut(row_len)
            .with_min_len(8)
            .enumerate()
            .for_each(|(r, row)| f(r, row));
    } else {
        for (r, row) in data.chunks_mut(row_len).enumerate() {
            f(r, row);
        }
    }
}

/// Packs up to 64 booleans, the first into bit 0.
#[inline]
fn pack(bits: impl Iterator<Item = bool>) -> u64 {
    bits.enumerate()
        .fold(0u64, |w, (j, b)| w | ((b as u64) << j))
}

/// Row word `k` shifted so that bit `j` holds column `64 k + j + 1` (the
/// east neighbour); 0 past the end.
#[inline(always)]
fn east(row: &[u64], k: usize) -> u64 {
    let next = if k + 1 < row.len() { row[k + 1] } else { 0 };
    (row[k] >> 1) | (next << 63)
}

/// Row word `k` shifted so that bit `j` holds column `64 k + j - 1` (the
/// west neighbour); 0 before the start.
#[inline(always)]
fn west(row: &[u64], k: usize) -> u64 {
    let prev = if k > 0 { row[k - 1] } else { 0 };
    (row[k] << 1) | (prev >> 63)
}

/// A pixel or its east or west neighbour.
#[inline(always)]
fn spread(row: &[u64], k: usize) -> u64 {
    row[k] | east(row, k) | west(row, k)
}

/// The eight neighbour words of 64 pixels, counter-clockwise from east.
struct Neighbours {
    e: u64,
    ne: u64,
    n: u64,
    nw: u64,
    w: u64,
    sw: u64,
    s: u64,
    se: u64,
}

impl Neighbours {
    #[inline(always)]
    fn at(up: &[u64], mid: &[u64], down: &[u64], k: usize) -> Neighbours {
        Neighbours {
            e: east(mid, k),
            ne: east(up, k),
            n: up[k],
            nw: west(up, k),
            w: west(mid, k),
            sw: west(down, k),
            s: down[k],
            se: east(down, k),
        }
    }
}

/// At least two of four bit-planes set.
#[inline(always)]
fn at_least_two(a: u64, b: u64, c: u64, d: u64) -> u64 {
    (a & b) | (c & d) | ((a | b) & (c | d))
}

/// Guo-Hall deletion conditions G1 & G2 & G3 (first subiteration) or
/// G1 & G2 & G3' (second), 64 pixels at once.
#[inline(always)]
fn thin_deletable(nb: &Neighbours, second: bool) -> u64 {
    let [x1, x2, x3, x4, x5, x6, x7, x8] = [nb.e, nb.ne, nb.n, nb.nw, nb.w, nb.sw, nb.s, nb.se];
    // G1: exactly one b_i = !x_{2i-1} & (x_{2i} | x_{2i+1}).
    let b1 = !x1 & (x2 | x3);
    let b2 = !x3 & (x4 | x5);
    let b3 = !x5 & (x6 | x7);
    let b4 = !x7 & (x8 | x1);
    let g1 = (b1 | b2 | b3 | b4) & !at_least_two(b1, b2, b3, b4);
    // G2: 2 <= min(n1, n2) <= 3.
    let (p1, p2, p3, p4) = (x1 | x2, x3 | x4, x5 | x6, x7 | x8);
    let (q1, q2, q3, q4) = (x2 | x3, x4 | x5, x6 | x7, x8 | x1);
    let g2 = at_least_two(p1, p2, p3, p4)
        & at_least_two(q1, q2, q3, q4)
        & !(p1 & p2 & p3 & p4 & q1 & q2 & q3 & q4);
    let g3 = if second {
        !((x6 | x7 | !x4) & x5)
    } else {
        !((x2 | x3 | !x8) & x1)
    };
    g1 & g2 & g3
}

/// Pratt's bridge patterns for a 0 pixel (Octave's `__bridge_lut_fun__`
/// rules), 64 pixels at once; `x0..x7` counter-clockwise from east.
#[inline(always)]
fn bridge_word(nb: &Neighbours) -> u64 {
    let [x0, x1, x2, x3, x4, x5, x6, x7] = [nb.e, nb.ne, nb.n, nb.nw, nb.w, nb.sw, nb.s, nb.se];
    // Two corners on one side and nothing else: not bridged.
    let only = |a: u64, b: u64, rest: u64| a & b & !rest;
    let l1 = only(x1, x3, x0 | x2 | x4 | x5 | x6 | x7);
    let l2 = only(x3, x5, x0 | x1 | x2 | x4 | x6 | x7);
    let l3 = only(x5, x7, x0 | x1 | x2 | x3 | x4 | x6);
    let l4 = only(x1, x7, x0 | x2 | x3 | x4 | x5 | x6);
    let pq = l1 | l2 | l3 | l4;
    let p6 = !x4 & !x6 & x5 & (x0 | x1 | x2);
    let p5 = !x2 & !x4 & x3 & (x0 | x6 | x7);
    let p4 = !x0 & !x2 & x1 & (x4 | x5 | x6);
    let p3 = !x0 & !x6 & x7 & (x2 | x3 | x4);
    let p2 = !x0 & !x4 & (x1 | x2 | x3) & (x5 | x6 | x7) & !pq;
    let p1 = !x2 & !x6 & (x3 | x4 | x5) & (x0 | x1 | x7) & !pq;
    p1 | p2 | p3 | p4 | p5 | p6
}

/// `bwmorph(img,'thin',n)`: Guo-Hall thinning, at most `max_iterations`
/// iterations (`None`: to convergence, MATLAB's `Inf`).
///
/// ```
/// use arcmap_core::morphology::{thin, BinaryImage};
/// let bar = BinaryImage::from_text("
///     .......
///     .#####.
///     .#####.
///     .#####.
///     .......
/// ");
/// assert_eq!(thin(&bar, None).count_ones(), 3);
/// ```
pub fn thin(img: &BinaryImage, max_iterations: Option<u32>) -> BinaryImage {
    BitImage::from_binary(img).thin(max_iterations).to_binary()
}

/// `bwmorph(img,'erode')`: erosion by `ones(3)`, outside pixels 1.
pub fn erode(img: &BinaryImage) -> BinaryImage {
    BitImage::from_binary(img).erode().to_binary()
}

/// `bwmorph(img,'dilate')`: dilation by `ones(3)`, outside pixels 0.
pub fn dilate(img: &BinaryImage) -> BinaryImage {
    BitImage::from_binary(img).dilate().to_binary()
}

/// `bwmorph(img,'open')`: erosion, then dilation, by `ones(3)`.
pub fn open(img: &BinaryImage) -> BinaryImage {
    BitImage::from_binary(img).open().to_binary()
}

/// `bwmorph(img,'bridge')`: one bridging pass.
pub fn bridge(img: &BinaryImage) -> BinaryImage {
    BitImage::from_binary(img).bridge().to_binary()
}

/// Dilates a map's occupied cells by `ones(3)` (e.g. ATM's display
/// dilation, `bwmorph(base_atm,'dilate')`); the result is binary.
pub fn dilate_map<T: Occupancy>(map: &Map<T>) -> BinaryMap {
    BitImage::from_map(map).dilate().to_map(map.spec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point2;

    /// Reference implementation: the neighbourhood code of skimage
    /// (`[[8,4,2],[16,0,1],[32,64,128]]`) and Guo-Hall conditions evaluated
    /// pixel by pixel, as `_generate_thin_luts` does.
    fn code(img: &BinaryImage, r: usize, c: usize) -> [bool; 8] {
        let g = |dr: isize, dc: isize| {
            let (rr, cc) = (r as isize + dr, c as isize + dc);
            rr >= 0 && cc >= 0 && img.get(rr as usize, cc as usize)
        };
        [
            g(0, 1),
            g(-1, 1),
            g(-1, 0),
            g(-1, -1),
            g(0, -1),
            g(1, -1),
            g(1, 0),
            g(1, 1),
        ]
    }

    fn reference_thin(img: &BinaryImage, n: Option<u32>) -> BinaryImage {
        let mut cur = img.clone();
        let mut it = 0;
        loop {
            if n.is_some_and(|n| it >= n) {
                break;
            }
            let before = cur.count_ones();
            for second in [false, true] {
                let mut next = cur.clone();
                for r in 0..cur.height {
                    for c in 0..cur.width {
                        if !cur.get(r, c) {
                            continue;
                        }
                        let b = code(&cur, r, c);
                        let mut s = 0;
                        for i in [0, 2, 4, 6] {
                            if !b[i] && (b[i + 1] || b[(i + 2) % 8]) {
                                s += 1;
                            }
                        }
                        let (mut n1, mut n2) = (0, 0);
                        for k in [1, 3, 5, 7] {
                            n1 += (b[k] || b[k - 1]) as u32;
                            n2 += (b[k] || b[(k + 1) % 8]) as u32;
                        }
                        let g2 = (2..=3).contains(&n1.min(n2));
                        let g3 = if second {
                            !((b[5] || b[6] || !b[3]) && b[4])
                        } else {
                            !((b[1] || b[2] || !b[7]) && b[0])
                        };
                        if s == 1 && g2 && g3 {
                            next.pixels[r * cur.width + c] = false;
                        }
                    }
                }
                cur = next;
            }
            it += 1;
            if cur.count_ones() == before {
                break;
            }
        }
        cur
    }

    use crate::test_rng::Lcg;

    fn random(w: usize, h: usize, p: f64, seed: u64) -> BinaryImage {
        let mut rng = Lcg(seed);
        let mut img = BinaryImage::new(w, h);
        for px in img.pixels.iter_mut() {
            *px = rng.unit() < p;
        }
        img
    }

    #[test]
    fn bitwise_thin_equals_reference_on_random_pictures() {
        // Widths around word boundaries exercise the shifts between words.
        for (i, &(w, h)) in [(5, 4), (63, 9), (64, 7), (65, 8), (130, 20), (200, 31)]
            .iter()
            .enumerate()
        {
            for (j, &p) in [0.3, 0.55, 0.8].iter().enumerate() {
                let img = random(w, h, p, (i * 10 + j) as u64);
                for n in [Some(1), Some(2), Some(4), None] {
                    assert_eq!(
                        thin(&img, n),
                        reference_thin(&img, n),
                        "{w}x{h} p={p} n={n:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn thick_line_thins_to_one_pixel() {
        let img = BinaryImage::from_text(
            "
            ..............
            .############.
            .############.
            .############.
            ..............
            ",
        );
        let t = thin(&img, None);
        // A single row survives, shortened by one pixel at each end.
        assert_eq!(t.to_text().lines().filter(|l| l.contains('#')).count(), 1);
        assert_eq!(t.count_ones(), 10);
        assert_eq!(
            t.to_text().lines().nth(2).unwrap(),
            "..##########..",
            "{}",
            t.to_text()
        );
    }

    #[test]
    fn isolated_pixels_and_lines_stay() {
        let img = BinaryImage::from_text(
            "
            #.......#
            .........
            ...#.....
            .........
            .#######.
            ",
        );
        assert_eq!(thin(&img, None), img);
    }

    #[test]
    fn idempotent_once_converged_and_never_adds() {
        for seed in 0..20 {
            let img = random(70, 40, 0.6, 100 + seed);
            let t = thin(&img, None);
            assert_eq!(thin(&t, None), t);
            assert_eq!(thin(&t, Some(1)), t);
            for (a, b) in t.pixels.iter().zip(&img.pixels) {
                assert!(!a | b, "thinning added a pixel");
            }
            // Fewer iterations remove a subset of what more remove.
            let t2 = thin(&img, Some(2));
            for ((a, b), c) in t.pixels.iter().zip(&t2.pixels).zip(&img.pixels) {
                assert!((!a | b) && (!b | c));
            }
        }
    }

    #[test]
    fn zero_iterations_is_identity() {
        let img = random(30, 30, 0.5, 9);
        assert_eq!(thin(&img, Some(0)), img);
    }

    #[test]
    fn dilate_erode_duality_and_borders() {
        for seed in 0..10 {
            let img = random(67, 23, 0.5, seed);
            let not = |i: &BinaryImage| BinaryImage {
                pixels: i.pixels.iter().map(|p| !p).collect(),
                ..i.clone()
            };
            assert_eq!(erode(&img), not(&dilate(&not(&img))));
            // Reference dilation / erosion pixel by pixel.
            let mut d = BinaryImage::new(67, 23);
            let mut e = BinaryImage::new(67, 23);
            for r in 0..23isize {
                for c in 0..67isize {
                    let mut any = false;
                    let mut all = true;
                    for dr in -1..=1 {
                        for dc in -1..=1 {
                            let (rr, cc) = (r + dr, c + dc);
                            let inside = rr >= 0 && cc >= 0 && rr < 23 && cc < 67;
                            let v = inside && img.get(rr as usize, cc as usize);
                            any |= v;
                            all &= v || !inside; // outside counts as 1
                        }
                    }
                    d.pixels[(r * 67 + c) as usize] = any;
                    e.pixels[(r * 67 + c) as usize] = all;
                }
            }
            assert_eq!(dilate(&img), d);
            assert_eq!(erode(&img), e);
        }
        // A full picture erodes to itself: the border is not eaten.
        let full = BinaryImage {
            pixels: vec![true; 12],
            ..BinaryImage::new(4, 3)
        };
        assert_eq!(erode(&full), full);
    }

    #[test]
    fn open_removes_thin_lines_keeps_blocks() {
        let img = BinaryImage::from_text(
            "
            ..........
            .####.....
            .####..#..
            .####..#..
            .......#..
            ##########
            ",
        );
        let o = open(&img);
        let expect = BinaryImage::from_text(
            "
            ..........
            .####.....
            .####.....
            .####.....
            ..........
            ..........
            ",
        );
        assert_eq!(o, expect, "\n{}", o.to_text());
    }

    /// All 512 3x3 patterns through `bridge`, as MATLAB's `makelut` indexes
    /// them (column-major weights `[1 8 64; 2 16 128; 4 32 256]`).
    fn bridge_lut() -> Vec<bool> {
        (0..512u32)
            .map(|idx| {
                let mut img = BinaryImage::new(3, 3);
                for bit in 0..9 {
                    let (c, r) = (bit / 3, bit % 3);
                    img.pixels[(r * 3 + c) as usize] = idx >> bit & 1 == 1;
                }
                bridge(&img).get(1, 1)
            })
            .collect()
    }

    #[test]
    fn bridge_has_119_patterns_and_known_entries() {
        let lut = bridge_lut();
        assert_eq!(lut.iter().filter(|&&b| b).count(), 256 + 119);
        // A 1 centre stays 1.
        assert!((0..512).filter(|i| i & 16 != 0).all(|i| lut[i]));
        // First entries of the MATLAB / Octave table (indices 0..48):
        // 0 x12, 1 1, 0 0, 1 x16 (centre set), then 0 1 0 0 0 1 0 0 1 1 0 0 1 1 0 0.
        let head: Vec<u8> = lut[..48].iter().map(|&b| b as u8).collect();
        let mut expect = vec![0u8; 12];
        expect.extend([1, 1, 0, 0]);
        expect.extend([1; 16]);
        expect.extend([0, 1, 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0]);
        assert_eq!(head, expect);
    }

    #[test]
    fn bridge_joins_one_pixel_gaps() {
        let img = BinaryImage::from_text(
            "
            .........
            .###.###.
            .........
            ....#....
            .........
            ....#....
            ",
        );
        let b = bridge(&img);
        assert!(b.get(1, 4), "horizontal gap");
        assert!(b.get(4, 4), "vertical gap");
        // Two corners on one side and nothing else are not bridged (the
        // exception of Pratt's rules), but the pixel between them is.
        let corners = BinaryImage::from_text(
            "
            #.#
            ...
            ...
            ",
        );
        let bc = bridge(&corners);
        assert!(!bc.get(1, 1));
        assert!(bc.get(0, 1), "the pixel between two corners of a row");
        // Already connected neighbours are not bridged.
        let l = BinaryImage::from_text(
            "
            ##.
            ...
            ...
            ",
        );
        assert!(!bridge(&l).get(1, 1));
    }

    #[test]
    fn map_round_trip_flips_rows() {
        let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 3, 2).unwrap();
        // Grid row 0 (bottom) = [1, 0, 0]; row 1 (top) = [0, 0, 1].
        let map = BinaryMap {
            spec,
            values: vec![1, 0, 0, 0, 0, 1],
        };
        let img = BinaryImage::from_map(&map);
        assert_eq!(img.to_text(), "..#\n#..\n");
        assert_eq!(img.to_map(spec), map);
        assert_eq!(BitImage::from_map(&map).to_map(spec), map);
        assert_eq!(BitImage::from_map(&map).to_binary(), img);
        let votes = VoteGrid::from_votes(spec, vec![3, 0, 0, 0, 0, 1]).unwrap();
        assert_eq!(BinaryImage::from_votes(&votes), img);
        assert_eq!(BitImage::from_votes(&votes).to_binary(), img);
        assert_eq!(dilate_map(&map).count_occupied(), 6);
    }

    #[test]
    fn large_pictures_take_the_parallel_path_with_the_same_results() {
        let (w, h) = (2100, 1000);
        let img = random(w, h, 0.5, 1234);
        let bits = BitImage::from_binary(&img);
        assert!(bits.words.len() >= PARALLEL_WORDS);
        assert_eq!(thin(&img, Some(2)), reference_thin(&img, Some(2)));
        // A single pixel dilates to a 3 x 3 block on the parallel path too.
        let mut one = BitImage::new(w, h);
        one.set(500, 1000, true);
        let d = one.dilate();
        assert_eq!(d.count_ones(), 9);
        assert!(d.get(499, 999) && d.get(501, 1001));
        let map_spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, w, h).unwrap();
        let m = d.to_map(map_spec);
        assert_eq!(BitImage::from_map(&m), d);
    }

    #[test]
    fn thread_count_does_not_change_results() {
        let img = BitImage::from_binary(&random(300, 200, 0.5, 77));
        let run = |n: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| (img.thin(Some(4)), img.open(), img.bridge().dilate()))
        };
        assert_eq!(run(1), run(2));
        assert_eq!(run(1), run(3));
    }
}
