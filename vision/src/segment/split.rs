//! Where one piece of the foreground mask holds several fragments that touch: the cores of the
//! fragments, found on the mask's distance transform.
//!
//! Thresholding the distance to the table at falling levels grows the piece back from its
//! deepest points. Two fragments that touch meet at a neck, where the distance is small, so
//! their parts grow separately until the level reaches the neck's and only then join. When two
//! parts join, each counts as a fragment's core if it rises well above the level at which they
//! join (to [`SplitParams::rise_ratio`] times it, and by [`SplitParams::min_rise_px`]), so bumps
//! and fibres along a torn edge never split a fragment. A core is the part as it was when it
//! joined the other, which is most of its fragment; three fragments in a row give three cores.
//!
//! This is a max-tree walk: pixels are added deepest first and joined to their added
//! neighbours with a union-find.

use std::collections::HashMap;

/// How pronounced a part must be to be a fragment of its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitParams {
    /// A part's deepest point must be at least this many times the level at which it came
    /// apart (default 3).
    pub rise_ratio: f32,
    /// ... and at least this many pixels above it (default 6).
    pub min_rise_px: f32,
}

impl Default for SplitParams {
    fn default() -> Self {
        Self {
            rise_ratio: 3.0,
            min_rise_px: 6.0,
        }
    }
}

/// One growing part: its pixels, its deepest distance, and whether cores were already taken
/// from inside it.
struct Part {
    pixels: Vec<u32>,
    deepest: f32,
    holds_cores: bool,
}

/// The cores of the fragments in the piece `pixels` (indices into a `width`×`height` grid
/// whose distance transform is `distance`). One core (the whole piece) when nothing splits.
pub fn fragment_cores(
    distance: &[f32],
    width: usize,
    height: usize,
    mut pixels: Vec<u32>,
    params: SplitParams,
) -> Vec<Vec<u32>> {
    pixels.sort_unstable_by(|&a, &b| distance[b as usize].total_cmp(&distance[a as usize]));
    const UNSEEN: u32 = u32::MAX;
    // Union-find over grid positions; UNSEEN until a pixel is added.
    let mut parent = vec![UNSEEN; width * height];
    let mut parts: HashMap<u32, Part> = HashMap::new();
    let mut cores = Vec::new();
    fn find(parent: &mut [u32], mut p: u32) -> u32 {
        while parent[p as usize] != p {
            let next = parent[parent[p as usize] as usize];
            parent[p as usize] = next;
            p = next;
        }
        p
    }
    let deep_enough = |part: &Part, level: f32| {
        part.deepest >= level * params.rise_ratio && part.deepest >= level + params.min_rise_px
    };
    for &p in &pixels {
        let level = distance[p as usize];
        parent[p as usize] = p;
        parts.insert(
            p,
            Part {
                pixels: vec![p],
                deepest: level,
                holds_cores: false,
            },
        );
        let (x, y) = ((p as usize % width) as i64, (p as usize / width) as i64);
        for (dx, dy) in [
            (-1i64, -1i64),
            (0, -1),
            (1, -1),
            (-1, 0),
            (1, 0),
            (-1, 1),
            (0, 1),
            (1, 1),
        ] {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                continue;
            }
            let n = (ny as usize * width + nx as usize) as u32;
            if parent[n as usize] == UNSEEN {
                continue;
            }
            let (a, b) = (find(&mut parent, p), find(&mut parent, n));
            if a == b {
                continue;
            }
            let (Some(mut pa), Some(mut pb)) = (parts.remove(&a), parts.remove(&b)) else {
                continue;
            };
            if deep_enough(&pa, level) && deep_enough(&pb, level) {
                for part in [&mut pa, &mut pb] {
                    if !part.holds_cores {
                        cores.push(part.pixels.clone());
                        part.holds_cores = true;
                    }
                }
            }
            // Merge the smaller into the larger.
            let (mut big, small, big_root, small_root) = if pa.pixels.len() >= pb.pixels.len() {
                (pa, pb, a, b)
            } else {
                (pb, pa, b, a)
            };
            big.pixels.extend_from_slice(&small.pixels);
            big.deepest = big.deepest.max(small.deepest);
            big.holds_cores |= small.holds_cores;
            parent[small_root as usize] = big_root;
            parts.insert(big_root, big);
        }
    }
    if cores.is_empty() {
        cores.push(pixels);
    }
    cores
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact Euclidean distance to the nearest pixel outside `inside` (brute force; small grids).
    fn distance_map(width: usize, height: usize, inside: &dyn Fn(usize, usize) -> bool) -> (Vec<f32>, Vec<u32>) {
        let outside: Vec<(usize, usize)> = (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .filter(|&(x, y)| !inside(x, y))
            .collect();
        let mut distance = vec![0.0f32; width * height];
        let mut pixels = Vec::new();
        for y in 0..height {
            for x in 0..width {
                if inside(x, y) {
                    distance[y * width + x] = outside
                        .iter()
                        .map(|&(ox, oy)| ((ox as f32 - x as f32).powi(2) + (oy as f32 - y as f32).powi(2)).sqrt())
                        .fold(f32::INFINITY, f32::min);
                    pixels.push((y * width + x) as u32);
                }
            }
        }
        (distance, pixels)
    }

    fn disc(cx: f32, cy: f32, r: f32) -> impl Fn(usize, usize) -> bool {
        move |x, y| (x as f32 - cx).powi(2) + (y as f32 - cy).powi(2) <= r * r
    }

    #[test]
    fn two_discs_that_touch_are_two_cores_and_a_bumpy_disc_is_one() {
        let (a, b) = (disc(20.0, 20.0, 14.0), disc(47.0, 22.0, 13.0));
        let (distance, pixels) = distance_map(70, 44, &|x, y| a(x, y) || b(x, y));
        let cores = fragment_cores(&distance, 70, 44, pixels, SplitParams::default());
        assert_eq!(cores.len(), 2);
        for core in &cores {
            let in_a = |p: &u32| a((*p % 70) as usize, (*p / 70) as usize);
            let in_b = |p: &u32| b((*p % 70) as usize, (*p / 70) as usize);
            // The few neck pixels where the parts joined may go either way.
            let mostly = |inside: usize| inside + 3 >= core.len();
            assert!(
                mostly(core.iter().filter(|p| in_a(p)).count()) || mostly(core.iter().filter(|p| in_b(p)).count()),
                "a core spans both discs"
            );
        }

        let (round, bump) = (disc(25.0, 25.0, 16.0), disc(42.0, 25.0, 3.0));
        let (distance, pixels) = distance_map(50, 50, &|x, y| round(x, y) || bump(x, y));
        assert_eq!(
            fragment_cores(&distance, 50, 50, pixels, SplitParams::default()).len(),
            1
        );
    }

    #[test]
    fn three_discs_in_a_row_are_three_cores() {
        let discs = [disc(15.0, 15.0, 12.0), disc(38.0, 15.0, 11.0), disc(61.0, 15.0, 12.0)];
        let (distance, pixels) = distance_map(76, 30, &|x, y| discs.iter().any(|d| d(x, y)));
        assert_eq!(
            fragment_cores(&distance, 76, 30, pixels, SplitParams::default()).len(),
            3
        );
    }
}
