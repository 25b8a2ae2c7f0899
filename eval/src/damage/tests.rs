//! The damage filters' tests: determinism, intensities, what each filter leaves intact.

use super::crumple::{affine_fit, crumple_maps};
use super::work::Work;
use super::*;
use crate::tear::{cut_fragments, TearParams};
use opencv::core::{self, Point, Scalar, Vector, CV_8UC1};
use opencv::imgproc;
use rand::Rng;

/// A paper-coloured torn-ish blob with dark text strokes, `size`×`size` px.
fn synthetic_fragment(size: i32, seed: u64) -> Mat {
    let mut rgba = Mat::new_rows_cols_with_default(size, size, CV_8UC4, Scalar::all(0.0)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let c = size as f32 / 2.0;
    let pts: Vector<Point> = (0..40)
        .map(|k| {
            let a = k as f32 / 40.0 * std::f32::consts::TAU;
            let r = c * rng.gen_range(0.75..0.92);
            Point::new((c + r * a.cos()) as i32, (c + r * a.sin()) as i32)
        })
        .collect();
    let mut polys = Vector::<Vector<Point>>::new();
    polys.push(pts);
    imgproc::fill_poly(
        &mut rgba,
        &polys,
        Scalar::new(215.0, 230.0, 238.0, 255.0),
        imgproc::LINE_8,
        0,
        Point::new(0, 0),
    )
    .unwrap();
    let mut mask = Mat::new_rows_cols_with_default(size, size, CV_8UC1, Scalar::all(0.0)).unwrap();
    imgproc::fill_poly(
        &mut mask,
        &polys,
        Scalar::all(255.0),
        imgproc::LINE_8,
        0,
        Point::new(0, 0),
    )
    .unwrap();
    // Text lines, drawn only on the paper.
    let mut text = rgba.try_clone().unwrap();
    for row in (size / 8..size - size / 8).step_by(18) {
        let mut x = size / 8;
        while x < size - size / 8 {
            let len = rng.gen_range(4..14);
            imgproc::line(
                &mut text,
                Point::new(x, row),
                Point::new(x + len, row + rng.gen_range(-3..4)),
                Scalar::new(30.0, 25.0, 20.0, 255.0),
                2,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
            x += len + rng.gen_range(3..8);
        }
    }
    text.copy_to_masked(&mut rgba, &mask).unwrap();
    rgba
}

fn pixels(m: &Mat) -> Vec<[u8; 4]> {
    m.data_bytes()
        .unwrap()
        .chunks_exact(4)
        .map(|p| [p[0], p[1], p[2], p[3]])
        .collect()
}

fn area(m: &Mat) -> usize {
    pixels(m).iter().filter(|p| p[3] > 0).count()
}

fn mean_gray_inside(m: &Mat) -> f64 {
    let px = pixels(m);
    let inside: Vec<_> = px.iter().filter(|p| p[3] > 0).collect();
    inside
        .iter()
        .map(|p| (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0)
        .sum::<f64>()
        / inside.len() as f64
}

/// Pixels transparent in `before` stay transparent and black in `after`.
fn assert_outside_untouched(before: &Mat, after: &Mat) {
    for (i, (a, b)) in pixels(before).iter().zip(pixels(after)).enumerate() {
        if a[3] == 0 {
            assert_eq!(b, [0, 0, 0, 0], "pixel {i} outside the fragment changed");
        }
    }
}

#[test]
fn levels_names_and_intensities() {
    for level in DamageLevel::all() {
        assert_eq!(level.name().parse::<DamageLevel>().unwrap(), level);
        assert_eq!(level.to_string(), level.name());
    }
    assert_eq!("Very_Strong".parse::<DamageLevel>().unwrap(), DamageLevel::VeryStrong);
    assert!("severe".parse::<DamageLevel>().is_err());
    for v in MediumVariant::all() {
        assert_eq!(v.name().parse::<MediumVariant>().unwrap(), v);
    }
    assert!(DamageLevel::None < DamageLevel::VeryStrong);
    assert!(Damage::for_level(DamageFamily::Classic, DamageLevel::None, MediumVariant::Burn).is_none());
    let m = Damage::for_level(DamageFamily::Classic, DamageLevel::Medium, MediumVariant::Stain);
    assert_eq!((m.burn, m.stain, m.crumple), (0.0, 0.5, 0.0));
    let s = Damage::for_level(DamageFamily::Classic, DamageLevel::Strong, MediumVariant::Burn);
    assert_eq!((s.burn, s.stain, s.crumple), (0.7, 0.7, 0.7));
    let v = Damage::for_level(DamageFamily::Classic, DamageLevel::VeryStrong, MediumVariant::Crumple);
    assert_eq!((v.burn, v.stain, v.crumple), (1.0, 1.0, 1.0));
    let json = serde_json::to_string(&DamageLevel::VeryStrong).unwrap();
    assert_eq!(
        serde_json::from_str::<DamageLevel>(&json).unwrap(),
        DamageLevel::VeryStrong
    );
    let d: Damage = serde_json::from_str(&serde_json::to_string(&v).unwrap()).unwrap();
    assert_eq!(d, v);
}

#[test]
fn none_leaves_the_image_unchanged() {
    let f = synthetic_fragment(200, 1);
    let out = apply_damage(&f, &Damage::default(), 5).unwrap();
    assert_eq!(out.data_bytes().unwrap(), f.data_bytes().unwrap());
}

#[test]
fn rejects_bad_input() {
    let f = synthetic_fragment(50, 1);
    let bad = Damage {
        burn: 1.5,
        ..Damage::default()
    };
    assert!(matches!(
        apply_damage(&f, &bad, 0),
        Err(DamageError::InvalidIntensity { .. })
    ));
    let nan = Damage {
        stain: f64::NAN,
        ..Damage::default()
    };
    assert!(matches!(
        apply_damage(&f, &nan, 0),
        Err(DamageError::InvalidIntensity { .. })
    ));
    for archival in [
        Damage {
            water: -0.1,
            ..Damage::default()
        },
        Damage {
            camera: f64::INFINITY,
            ..Damage::default()
        },
    ] {
        assert!(matches!(
            apply_damage(&f, &archival, 0),
            Err(DamageError::InvalidIntensity { .. })
        ));
    }
    assert!(matches!(
        apply_damage(&Mat::default(), &Damage::default(), 0),
        Err(DamageError::EmptyFragment)
    ));
    let bgr = Mat::new_rows_cols_with_default(10, 10, core::CV_8UC3, Scalar::all(0.0)).unwrap();
    assert!(matches!(
        apply_damage(&bgr, &Damage::default(), 0),
        Err(DamageError::NotBgra(_))
    ));
    let empty = Mat::new_rows_cols_with_default(10, 10, CV_8UC4, Scalar::all(0.0)).unwrap();
    let out = apply_damage(
        &empty,
        &Damage::for_level(DamageFamily::Classic, DamageLevel::VeryStrong, MediumVariant::Burn),
        0,
    )
    .unwrap();
    assert_eq!(area(&out), 0);
}

#[test]
fn tiny_and_borderless_fragments_do_not_panic() {
    for family in DamageFamily::all() {
        let all = Damage::for_level(family, DamageLevel::VeryStrong, MediumVariant::Burn);
        for (w, h) in [(1, 1), (3, 2), (2, 40), (64, 64)] {
            let opaque =
                Mat::new_rows_cols_with_default(h, w, CV_8UC4, Scalar::new(200.0, 210.0, 220.0, 255.0)).unwrap();
            let out = apply_damage(&opaque, &all, 1).unwrap();
            assert_eq!((out.cols(), out.rows()), (w, h), "{family}");
            assert!(area(&out) * 2 >= area(&opaque), "{family}");
        }
    }
}

#[test]
fn burn_eats_the_edge_but_keeps_half() {
    let f = synthetic_fragment(300, 2);
    let before = area(&f);
    for (intensity, min_loss) in [(0.5, 0.01), (1.0, 0.04)] {
        for seed in 0..4 {
            let out = apply_damage(
                &f,
                &Damage {
                    burn: intensity,
                    ..Damage::default()
                },
                seed,
            )
            .unwrap();
            assert_outside_untouched(&f, &out);
            let after = area(&out);
            assert!(after < before, "burn {intensity} did not eat anything");
            let kept = after as f64 / before as f64;
            assert!(kept >= 0.5, "burn {intensity} kept only {kept:.2}");
            assert!(kept <= 1.0 - min_loss, "burn {intensity} kept {kept:.3}");
            // Char: some remaining pixels are near black although the paper had none
            // that dark apart from the thin text.
            let dark = pixels(&out)
                .iter()
                .filter(|p| p[3] > 0 && p[0] < 40 && p[1] < 40 && p[2] < 45)
                .count();
            let dark_before = pixels(&f)
                .iter()
                .filter(|p| p[3] > 0 && p[0] < 40 && p[1] < 40 && p[2] < 45)
                .count();
            assert!(dark > dark_before, "no char band");
        }
    }
}

#[test]
fn stain_darkens_but_keeps_the_area() {
    let f = synthetic_fragment(300, 3);
    for seed in 0..3 {
        let out = apply_damage(
            &f,
            &Damage {
                stain: 0.7,
                ..Damage::default()
            },
            seed,
        )
        .unwrap();
        assert_outside_untouched(&f, &out);
        assert_eq!(area(&out), area(&f));
        assert_eq!(
            pixels(&out).iter().map(|p| p[3]).collect::<Vec<_>>(),
            pixels(&f).iter().map(|p| p[3]).collect::<Vec<_>>()
        );
        let (g0, g1) = (mean_gray_inside(&f), mean_gray_inside(&out));
        assert!(g1 < g0 - 1.0, "mean gray {g0:.1} -> {g1:.1}");
        assert!(g1 > 0.6 * g0, "stain too dark: {g0:.1} -> {g1:.1}");
    }
}

#[test]
fn crumple_keeps_the_outline_and_shades() {
    let f = synthetic_fragment(300, 4);
    let out = apply_damage(
        &f,
        &Damage {
            crumple: 1.0,
            ..Damage::default()
        },
        9,
    )
    .unwrap();
    assert_outside_untouched(&f, &out);
    let (a0, a1) = (area(&f) as f64, area(&out) as f64);
    assert!((a1 / a0 - 1.0).abs() < 0.03, "area {a0} -> {a1}");
    // Shading and warp change many pixels, but mildly on average.
    let (p0, p1) = (pixels(&f), pixels(&out));
    let mut changed = 0usize;
    let mut total_diff = 0.0f64;
    let mut inside = 0usize;
    for (a, b) in p0.iter().zip(&p1) {
        if a[3] > 0 {
            inside += 1;
            let d: i32 = (0..3).map(|c| (i32::from(a[c]) - i32::from(b[c])).abs()).sum();
            if d > 6 {
                changed += 1;
            }
            total_diff += f64::from(d) / 3.0;
        }
    }
    assert!(
        changed as f64 > 0.3 * inside as f64,
        "only {changed} of {inside} changed"
    );
    let mean_diff = total_diff / inside as f64;
    assert!(mean_diff < 40.0, "mean change {mean_diff:.1} is not mild");
    let (g0, g1) = (mean_gray_inside(&f), mean_gray_inside(&out));
    assert!((g0 - g1).abs() < 0.1 * g0, "shading moved the mean {g0:.1} -> {g1:.1}");
}

#[test]
fn crumple_warp_has_no_mean_shift_rotation_or_scale() {
    // So the ground-truth pose stays valid: the warp only moves content locally.
    let f = synthetic_fragment(300, 6);
    let frag = Work::new(&f, true).unwrap();
    let w = frag.width as usize;
    for seed in 0..4 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let maps = crumple_maps(&frag, 1.0, &mut rng).unwrap();
        let dx: Vec<f32> = maps.map_x.iter().enumerate().map(|(i, m)| m - (i % w) as f32).collect();
        let dy: Vec<f32> = maps.map_y.iter().enumerate().map(|(i, m)| m - (i / w) as f32).collect();
        let (fx, fy) = (affine_fit(&frag, &dx), affine_fit(&frag, &dy));
        for v in fx.iter().chain(&fy) {
            assert!(v.abs() < 1e-3, "seed {seed}: affine part {fx:?} {fy:?}");
        }
        // But it does move content, by at most a little more than 1.5 % of the size.
        let peak = dx.iter().chain(&dy).fold(0.0f32, |a, v| a.max(v.abs()));
        assert!(peak > 0.5 && peak < 0.015 * frag.size + 3.0, "peak displacement {peak}");
        // Outside the paper nothing moves, and the shading stays within ±15 % plus creases.
        for i in 0..frag.len() {
            if frag.alpha[i] == 0 {
                assert_eq!((dx[i], dy[i]), (0.0, 0.0));
            } else {
                assert!((0.5..1.5).contains(&maps.shade[i]), "shade {}", maps.shade[i]);
            }
        }
    }
}

#[test]
fn deterministic_per_seed() {
    let f = synthetic_fragment(160, 5);
    let d = Damage::for_level(DamageFamily::Classic, DamageLevel::VeryStrong, MediumVariant::Burn);
    let a = apply_damage(&f, &d, 3).unwrap();
    let b = apply_damage(&f, &d, 3).unwrap();
    let c = apply_damage(&f, &d, 4).unwrap();
    assert_eq!(a.data_bytes().unwrap(), b.data_bytes().unwrap());
    assert_ne!(a.data_bytes().unwrap(), c.data_bytes().unwrap());
    assert_eq!((a.cols(), a.rows()), (f.cols(), f.rows()));
    assert_eq!(a.typ(), CV_8UC4);
}

#[test]
fn very_strong_on_a_torn_fragment_keeps_half_and_stays_inside() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/references/typewritten/letter-1972.png"
    );
    let page = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_COLOR).unwrap();
    assert!(!page.empty(), "could not read {path}");
    let fragments = cut_fragments(&page, 3, 8, &TearParams::default()).unwrap();
    for (k, f) in fragments.iter().enumerate() {
        let d = Damage::for_level(DamageFamily::Classic, DamageLevel::VeryStrong, MediumVariant::Burn);
        let out = apply_damage(&f.rgba, &d, k as u64).unwrap();
        assert_outside_untouched(&f.rgba, &out);
        let kept = area(&out) as f64 / area(&f.rgba) as f64;
        assert!((0.5..0.99).contains(&kept), "fragment {k} kept {kept:.2}");
    }
}

fn gray_values_inside(m: &Mat) -> Vec<f64> {
    pixels(m)
        .iter()
        .filter(|p| p[3] > 0)
        .map(|p| (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0)
        .collect()
}

/// The share of paper pixels whose colour moved by more than `by` in some channel.
fn changed_share(before: &Mat, after: &Mat, by: u8) -> f64 {
    let (a, b) = (pixels(before), pixels(after));
    let paper: Vec<usize> = (0..a.len()).filter(|&i| a[i][3] > 0 && b[i][3] > 0).collect();
    let changed = paper
        .iter()
        .filter(|&&i| (0..3).any(|c| a[i][c].abs_diff(b[i][c]) > by))
        .count();
    changed as f64 / paper.len().max(1) as f64
}

fn one_kind(kind: MediumVariant, intensity: f64) -> Damage {
    let mut damage = Damage::default();
    *damage.intensity_mut(kind) = intensity;
    damage
}

#[test]
fn the_families_deal_their_own_kinds() {
    assert_eq!(DamageFamily::Classic.kinds().len(), 3);
    assert_eq!(DamageFamily::Archival.kinds().len(), 6);
    for family in DamageFamily::all() {
        assert_eq!(family.name().parse::<DamageFamily>().unwrap(), family);
        let strong = Damage::for_level(family, DamageLevel::Strong, family.kinds()[0]);
        for kind in MediumVariant::all() {
            let expected = if family.kinds().contains(&kind) { 0.7 } else { 0.0 };
            assert_eq!(strong.intensity(kind), expected, "{family} {kind}");
        }
    }
    let water = Damage::for_level(DamageFamily::Archival, DamageLevel::Medium, MediumVariant::Water);
    assert_eq!(water.water, 0.5);
    assert_eq!(water.intensity(MediumVariant::Burn), 0.0);
    assert!("acid".parse::<DamageFamily>().is_err());
    // Old reports, written before the archival kinds, still read.
    let old: Damage = serde_json::from_str(r#"{"burn":0.5,"stain":0.0,"crumple":0.0}"#).unwrap();
    assert_eq!(old, one_kind(MediumVariant::Burn, 0.5));
}

#[test]
fn every_archival_kind_changes_the_paper_and_nothing_outside() {
    let f = synthetic_fragment(300, 6);
    for &kind in DamageFamily::Archival.kinds() {
        for intensity in [0.5, 1.0] {
            let damage = one_kind(kind, intensity);
            let out = apply_damage(&f, &damage, 7).unwrap();
            assert_outside_untouched(&f, &out);
            assert_eq!(
                out.data_bytes().unwrap(),
                apply_damage(&f, &damage, 7).unwrap().data_bytes().unwrap()
            );
            let changed = changed_share(&f, &out, 6);
            assert!(
                changed > 0.01,
                "{kind} {intensity}: only {changed:.3} of the paper changed"
            );
            if kind != MediumVariant::Loss {
                assert_eq!(area(&out), area(&f), "{kind} changed the outline");
            }
        }
    }
}

#[test]
fn water_stains_reach_over_large_areas_with_tide_lines() {
    let f = synthetic_fragment(400, 7);
    let mut shares = Vec::new();
    for seed in 0..4 {
        let out = apply_damage(&f, &one_kind(MediumVariant::Water, 1.0), seed).unwrap();
        shares.push(changed_share(&f, &out, 8));
        // A tide line is darker than the stain's body: some paper pixels darken by a third.
        let dark_lines = pixels(&f)
            .iter()
            .zip(pixels(&out))
            .filter(|(a, b)| a[3] > 0 && a[0] > 150 && f64::from(b[0]) < 0.67 * f64::from(a[0]))
            .count();
        assert!(dark_lines > 100, "seed {seed}: no tide line ({dark_lines} px)");
    }
    let mean = shares.iter().sum::<f64>() / shares.len() as f64;
    assert!(mean > 0.3, "water stains cover {shares:?} of the paper");
}

#[test]
fn fading_lightens_the_ink_and_keeps_the_paper() {
    let f = synthetic_fragment(300, 8);
    let out = apply_damage(&f, &one_kind(MediumVariant::Fading, 1.0), 1).unwrap();
    let (before, after) = (pixels(&f), pixels(&out));
    let ink: Vec<usize> = (0..before.len())
        .filter(|&i| before[i][3] > 0 && before[i][0] < 60)
        .collect();
    assert!(ink.len() > 200);
    let lifted = ink.iter().filter(|&&i| after[i][0] > before[i][0] + 60).count();
    assert!(
        lifted * 2 > ink.len(),
        "only {lifted} of {} ink pixels faded",
        ink.len()
    );
    let paper: Vec<usize> = (0..before.len())
        .filter(|&i| before[i][3] > 0 && before[i][0] > 200)
        .collect();
    let moved = paper
        .iter()
        .filter(|&&i| after[i][0].abs_diff(before[i][0]) > 8)
        .count();
    assert!(
        moved * 10 < paper.len(),
        "{moved} of {} paper pixels moved",
        paper.len()
    );
}

#[test]
fn paper_loss_removes_at_most_a_third() {
    let f = synthetic_fragment(300, 9);
    let before = area(&f);
    for seed in 0..6 {
        let out = apply_damage(&f, &one_kind(MediumVariant::Loss, 1.0), seed).unwrap();
        assert_outside_untouched(&f, &out);
        let kept = area(&out) as f64 / before as f64;
        assert!((2.0 / 3.0..0.995).contains(&kept), "seed {seed}: kept {kept:.3}");
    }
}

#[test]
fn the_camera_blurs_and_adds_noise() {
    let f = synthetic_fragment(300, 10);
    let out = apply_damage(&f, &one_kind(MediumVariant::Camera, 1.0), 2).unwrap();
    let gradient_energy = |m: &Mat| {
        let px = pixels(m);
        let w = m.cols() as usize;
        let mut sum = 0.0;
        for i in 0..px.len() - 1 {
            if i % w + 1 < w && px[i][3] == 255 && px[i + 1][3] == 255 {
                sum += f64::from(px[i][1].abs_diff(px[i + 1][1])).powi(2);
            }
        }
        sum
    };
    // Text edges are softened: less gradient energy overall despite the noise.
    assert!(gradient_energy(&out) < 0.8 * gradient_energy(&f));
    // The flat paper is no longer flat.
    let paper_before: Vec<f64> = gray_values_inside(&f).into_iter().filter(|&g| g > 200.0).collect();
    assert!(paper_before.len() > 1000);
    let spread = folio_core::stats::rms(
        pixels(&out)
            .iter()
            .zip(pixels(&f))
            .filter(|(_, a)| a[3] == 255 && a[0] > 200)
            .map(|(b, a)| f64::from(b[1]) - f64::from(a[1])),
    );
    assert!(spread.is_some_and(|s| s > 2.0), "paper noise {spread:?}");
}

#[test]
fn archival_very_strong_on_torn_fragments_keeps_most_of_them() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/references/handwritten/letter-1882.jpg"
    );
    let page = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_COLOR).unwrap();
    assert!(!page.empty(), "could not read {path}");
    let fragments = cut_fragments(&page, 3, 11, &TearParams::default()).unwrap();
    for (k, f) in fragments.iter().enumerate() {
        let d = Damage::for_level(DamageFamily::Archival, DamageLevel::VeryStrong, MediumVariant::Water);
        let out = apply_damage(&f.rgba, &d, k as u64).unwrap();
        assert_outside_untouched(&f.rgba, &out);
        let kept = area(&out) as f64 / area(&f.rgba) as f64;
        assert!((0.6..0.995).contains(&kept), "fragment {k} kept {kept:.2}");
        assert!(changed_share(&f.rgba, &out, 10) > 0.5);
    }
}
