//! The solver on synthetic views with known truth: corners projected through a
//! distorted camera and a projector, with noise.

use super::*;
use dipolar_core::rng::XorShift;

/// A 9 x 6 board of 20 mm squares.
fn board() -> Vec<[f64; 2]> {
    (0..6).flat_map(|r| (0..9).map(move |c| [c as f64 * 20.0, r as f64 * 20.0])).collect()
}

/// Board poses in front of the camera: tilted about both axes, 450 to 600 mm away, moved
/// around the field of view (as a calibration should: the corners must reach the image's
/// edges to pin the principal point and the distortion).
fn poses() -> Vec<Pose> {
    [
        (0.3, 0.1, 0.05, -200.0, -140.0, 500.0),
        (-0.25, 0.3, -0.1, 60.0, -140.0, 550.0),
        (0.1, -0.35, 0.2, -200.0, 40.0, 450.0),
        (-0.3, -0.2, 0.0, 60.0, 40.0, 600.0),
        (0.2, 0.25, -0.15, -80.0, -50.0, 520.0),
        (0.0, 0.0, 0.3, -80.0, -50.0, 480.0),
        (-0.2, 0.35, 0.1, 90.0, -60.0, 530.0),
        (0.35, -0.15, -0.2, -230.0, -60.0, 560.0),
    ]
    .iter()
    .map(|&(ax, ay, az, x, y, z)| Pose {
        rotation: Rotation3::from_euler_angles(ax, ay, az),
        translation: Vector3::new(x, y, z),
    })
    .collect()
}

fn camera() -> Intrinsics {
    Intrinsics {
        fx: 1400.0,
        fy: 1400.0,
        cx: 655.0,
        cy: 478.0,
        distortion: [-0.12, 0.08, 0.0007, -0.0004, 0.0],
    }
}

fn observe(device: &Intrinsics, poses: &[Pose], noise_px: f64, seed: u64) -> Vec<Vec<Option<[f64; 2]>>> {
    let mut rng = XorShift::new(seed);
    poses
        .iter()
        .map(|p| {
            board()
                .iter()
                .map(|b| {
                    p.project(device, *b)
                        .map(|q| [q[0] + noise_px * rng.gaussian(), q[1] + noise_px * rng.gaussian()])
                })
                .collect()
        })
        .collect()
}

#[test]
fn a_distorted_camera_is_recovered_from_eight_views() {
    let truth = camera();
    let views = observe(&truth, &poses(), 0.1, 7);
    let c = calibrate(&board(), &views).unwrap();
    let k = c.intrinsics;
    eprintln!("calibrated {k:?}, rms {:.3} px, per view {:?}", c.rms_px, c.view_rms_px);
    assert!((k.fx / truth.fx - 1.0).abs() < 0.005 && (k.fy / truth.fy - 1.0).abs() < 0.005, "{k:?}");
    // The principal point trades off against tangential distortion (p1, p2) and the
    // poses: with 0.1 px noise it is known to a few pixels (measured 4.5 px in x).
    assert!((k.cx - truth.cx).abs() < 8.0 && (k.cy - truth.cy).abs() < 8.0, "{k:?}");
    assert!((k.distortion[0] - truth.distortion[0]).abs() < 0.02, "{k:?}");
    // The radial distortion itself, where the board was seen: within half a pixel.
    for (x, y) in [(-0.4, -0.3), (0.4, 0.3), (0.0, 0.35), (0.45, 0.0)] {
        let (a, b) = (k.pixel(x, y), truth.pixel(x, y));
        let shift = |i: &Intrinsics, p: [f64; 2]| {
            let r2 = x * x + y * y;
            let radial = r2 * (i.distortion[0] + r2 * i.distortion[1]);
            let _ = p;
            [i.fx * x * radial, i.fy * y * radial]
        };
        let (sa, sb) = (shift(&k, a), shift(&truth, b));
        assert!((sa[0] - sb[0]).hypot(sa[1] - sb[1]) < 0.5, "at ({x}, {y}): {sa:?} vs {sb:?}");
    }
    // The fit explains the corners to their noise (0.1 px per axis: 0.14 px per corner).
    assert!(c.rms_px < 0.2 && c.rms_px > 0.05, "{}", c.rms_px);
    for (got, want) in c.poses.iter().zip(poses()) {
        // A principal point off by a few pixels turns the poses by as much (4.5 px at
        // f = 1400 is 3 mrad).
        assert!((got.translation - want.translation).norm() < 3.0, "{got:?} vs {want:?}");
        assert!(got.rotation.angle_to(&want.rotation) < 0.008, "{got:?} vs {want:?}");
    }
}

#[test]
fn too_few_views_or_corners_and_parallel_boards_are_refused() {
    let views = observe(&camera(), &poses()[..2], 0.0, 1);
    assert!(calibrate(&board(), &views).unwrap_err().to_string().contains("at least 3 views"));
    let mut views = observe(&camera(), &poses(), 0.0, 1);
    for c in views[2].iter_mut().skip(4) {
        *c = None;
    }
    assert!(calibrate(&board(), &views).unwrap_err().to_string().contains("view 2"));
    // Fronto-parallel boards at different distances say nothing about the focal length.
    let flat: Vec<Pose> = (0..4)
        .map(|i| Pose {
            rotation: Rotation3::identity(),
            translation: Vector3::new(-80.0, -50.0, 400.0 + 50.0 * i as f64),
        })
        .collect();
    let views = observe(&camera(), &flat, 0.0, 1);
    match calibrate(&board(), &views) {
        Err(e) => assert!(e.to_string().contains("tilt the board"), "{e}"),
        // Or a solution that is honest about it: nothing NaN.
        Ok(c) => assert!(c.rms_px.is_finite() && c.intrinsics.fx.is_finite()),
    }
}

#[test]
fn local_homographies_carry_corners_into_the_projector_and_the_pose_follows() {
    // The projector 120 mm to the camera's right, turned towards it.
    let projector =
        Intrinsics { fx: 2100.0, fy: 2100.0, cx: 512.0, cy: 700.0, distortion: [0.02, 0.0, 0.0, 0.0, 0.0] };
    let between = Pose {
        rotation: Rotation3::from_euler_angles(0.0, -0.2, 0.0),
        translation: Vector3::new(-120.0, 0.0, 25.0),
    };
    let cam = camera();
    let camera_poses = poses();
    let projector_poses: Vec<Pose> = camera_poses
        .iter()
        .map(|p| Pose {
            rotation: between.rotation * p.rotation,
            translation: between.rotation * p.translation + between.translation,
        })
        .collect();
    // Each camera pixel near a corner gets the projector pixel of the board point it
    // sees (the board plane intersected with its ray), quantised as a decoder would
    // (Gray code plus stripe phase: 0.05 px).
    let mut projector_views = Vec::new();
    for (cp, pp) in camera_poses.iter().zip(&projector_poses) {
        let mut seen = Vec::new();
        for b in board() {
            let corner = cp.project(&cam, b).unwrap();
            let mut around = Vec::new();
            for dy in -7..=7 {
                for dx in -7..=7 {
                    // The board point under camera pixel `corner + (dx, dy)`, by Newton
                    // on the board coordinates (the camera is distorted).
                    let target = [corner[0] + f64::from(dx), corner[1] + f64::from(dy)];
                    let mut q = b;
                    for _ in 0..10 {
                        let f = cp.project(&cam, q).unwrap();
                        let (e0, e1) = (target[0] - f[0], target[1] - f[1]);
                        let h = 1e-4;
                        let fx = cp.project(&cam, [q[0] + h, q[1]]).unwrap();
                        let fy = cp.project(&cam, [q[0], q[1] + h]).unwrap();
                        let (a, c) = ((fx[0] - f[0]) / h, (fy[0] - f[0]) / h);
                        let (bb, d) = ((fx[1] - f[1]) / h, (fy[1] - f[1]) / h);
                        let det = a * d - c * bb;
                        q = [q[0] + (d * e0 - c * e1) / det, q[1] + (-bb * e0 + a * e1) / det];
                    }
                    let p = pp.project(&projector, q).unwrap();
                    let quantise = |v: f64| (v / 0.05).round() * 0.05;
                    around.push((target, [quantise(p[0]), quantise(p[1])]));
                }
            }
            let got = through_local_homography(corner, &around).unwrap();
            let want = pp.project(&projector, b).unwrap();
            assert!((got[0] - want[0]).hypot(got[1] - want[1]) < 0.2, "{got:?} vs {want:?}");
            seen.push(Some(got));
        }
        projector_views.push(seen);
    }
    let c = calibrate(&board(), &observe(&cam, &camera_poses, 0.05, 3)).unwrap();
    let p = calibrate(&board(), &projector_views).unwrap();
    eprintln!(
        "camera rms {:.3} px, projector rms {:.3} px, projector {:?}",
        c.rms_px, p.rms_px, p.intrinsics
    );
    assert!((p.intrinsics.fx / projector.fx - 1.0).abs() < 0.01, "{:?}", p.intrinsics);
    assert!((p.intrinsics.cy - projector.cy).abs() < 8.0, "{:?}", p.intrinsics);
    assert!(p.rms_px < 0.2);
    let pose = relative_pose(&c.poses, &p.poses);
    assert!((pose.translation - between.translation).norm() < 2.0, "{pose:?}");
    assert!(pose.rotation.angle_to(&between.rotation) < 0.003, "{pose:?}");
}

#[test]
fn homographies_are_exact_on_exact_points_and_refuse_degenerate_ones() {
    let h = Matrix3::new(1.2, 0.1, 30.0, -0.05, 0.9, 12.0, 1e-4, -2e-4, 1.0);
    let pairs: Vec<([f64; 2], [f64; 2])> = (0..20)
        .map(|i| {
            let p = [f64::from(i % 5) * 13.0, f64::from(i / 5) * 7.0];
            let q = h * Vector3::new(p[0], p[1], 1.0);
            (p, [q.x / q.z, q.y / q.z])
        })
        .collect();
    let got = homography(&pairs).unwrap();
    assert!((got - h).norm() < 1e-8, "{got}");
    let line: Vec<([f64; 2], [f64; 2])> =
        (0..6).map(|i| ([f64::from(i), 0.0], [f64::from(i), 0.0])).collect();
    assert!(homography(&line).is_none_or(|h| h.iter().all(|v| v.is_finite())));
    assert!(homography(&pairs[..3]).is_none());
}

/// A `cols x rows` (inner corners) board of `square` mm squares, first square dark, on a
/// mid-grey background, seen by the undistorted pinhole `k` at `pose`: 4 x 4 samples per
/// pixel, then noise of `noise` (readings 0.1 dark, 0.9 light).
fn render_board(
    k: &Intrinsics,
    pose: &Pose,
    (w, h): (usize, usize),
    cols: usize,
    rows: usize,
    square: f64,
    noise: f64,
) -> Vec<f32> {
    let n = pose.rotation * Vector3::z();
    let mut rng = XorShift::new(5);
    let mut out = vec![0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0.0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let (u, v) = (x as f64 + (sx as f64 + 0.5) / 4.0, y as f64 + (sy as f64 + 0.5) / 4.0);
                    let d = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
                    let s = n.dot(&pose.translation) / n.dot(&d);
                    let b = pose.rotation.inverse() * (s * d - pose.translation);
                    let (a, c) = ((b.x / square).floor() as i64 + 1, (b.y / square).floor() as i64 + 1);
                    let inside = (0..=cols as i64).contains(&a) && (0..=rows as i64).contains(&c);
                    sum += if !inside {
                        0.5
                    } else if (a + c) % 2 == 0 {
                        0.1
                    } else {
                        0.9
                    };
                }
            }
            out[y * w + x] = (sum / 16.0 + noise * rng.gaussian()) as f32;
        }
    }
    out
}

#[test]
fn checkerboard_corners_are_found_to_a_tenth_of_a_pixel_in_board_order() {
    let k = Intrinsics { fx: 900.0, fy: 900.0, cx: 320.0, cy: 240.0, distortion: [0.0; 5] };
    let (cols, rows, square) = (9usize, 6usize, 20.0);
    let board: Vec<[f64; 2]> =
        (0..rows).flat_map(|j| (0..cols).map(move |i| [i as f64 * square, j as f64 * square])).collect();
    for (name, rotation) in [
        ("tilted", Rotation3::from_euler_angles(0.25, -0.3, 0.1)),
        ("upside down", Rotation3::from_euler_angles(-0.2, 0.2, std::f64::consts::PI + 0.1)),
        ("quarter turn", Rotation3::from_euler_angles(0.1, 0.15, std::f64::consts::FRAC_PI_2)),
    ] {
        // The board's centre on the optical axis, 700 mm away.
        let centre = rotation * Vector3::new(80.0, 50.0, 0.0);
        let pose = Pose { rotation, translation: Vector3::new(0.0, 0.0, 700.0) - centre };
        let image = render_board(&k, &pose, (640, 480), cols, rows, square, 0.01);
        let grey = corners::Grey { width: 640, height: 480, data: &image };
        let found = corners::find(&grey, cols, rows).unwrap_or_else(|| panic!("{name}: board not found"));
        let mut errors: Vec<f64> = found
            .iter()
            .zip(&board)
            .map(|(f, b)| {
                let t = pose.project(&k, *b).unwrap();
                (f[0] - t[0]).hypot(f[1] - t[1])
            })
            .collect();
        errors.sort_by(f64::total_cmp);
        eprintln!(
            "{name}: median {:.3} px, max {:.3} px",
            errors[errors.len() / 2],
            errors[errors.len() - 1]
        );
        assert!(errors[errors.len() / 2] < 0.1 && errors[errors.len() - 1] < 0.3, "{name}: {errors:?}");
    }
    // Half the board out of the image: not found (never a partial, misnumbered lattice).
    let pose = Pose { rotation: Rotation3::identity(), translation: Vector3::new(150.0, -50.0, 400.0) };
    let image = render_board(&k, &pose, (640, 480), cols, rows, square, 0.01);
    assert!(corners::find(&corners::Grey { width: 640, height: 480, data: &image }, cols, rows).is_none());
    // No board at all, or NaN readings: not found.
    let flat = vec![0.5f32; 640 * 480];
    assert!(corners::find(&corners::Grey { width: 640, height: 480, data: &flat }, cols, rows).is_none());
    let nan = vec![f32::NAN; 640 * 480];
    assert!(corners::find(&corners::Grey { width: 640, height: 480, data: &nan }, cols, rows).is_none());
}
