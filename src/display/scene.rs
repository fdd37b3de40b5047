//! The field scene: robots, the ball, targets, planned paths, the truth
//! where it differs, and the field's own layout.

use super::*;

impl Display {
    /// Each robot's target, and its path there through sub-goal and A*
    /// nodes.
    fn path_entities(&mut self, ts: Option<Timestamp>, f: &FrameMsgs, entities: &mut Vec<SceneEntity>) {
        let Some(paths) = &f.paths else { return };
        let from: BTreeMap<u32, (f64, f64)> = f
            .world
            .iter()
            .flat_map(|w| &w.robots)
            .filter_map(|r| r.observed.map(|p| (r.robot_id, (p.x_mm, p.y_mm))))
            .collect();
        for path in &paths.paths {
            let Some(target) = path.target else { continue };
            let names = Names::made(&mut self.names, Team::Home as i32, path.robot_id);
            let mut e = scene_entity(ts, names.target.clone(), vec![kv("robot_id", names.robot_id.clone()), kv("avoidance", path.avoidance.clone())]);
            let d = 0.03;
            e.spheres.push(SpherePrimitive {
                pose: Some(pose(target.x_mm, target.y_mm, 15.0, 0.0)),
                size: Some(Vector3 { x: d, y: d, z: d }),
                color: Some(rgba(TARGET)),
            });
            let points: Vec<Point3> = from
                .get(&path.robot_id)
                .copied()
                .into_iter()
                .chain(path.waypoints.iter().map(|w| (w.x_mm, w.y_mm)))
                .chain(path.sub_goal.map(|s| (s.x_mm, s.y_mm)))
                .chain([(target.x_mm, target.y_mm)])
                .map(|(x, y)| Point3 { x: m(x), y: m(y), z: 0.005 })
                .collect();
            if points.len() >= 2 {
                e.lines.push(LinePrimitive {
                    r#type: line_primitive::Type::LineStrip as i32,
                    pose: Some(pose(0.0, 0.0, 0.0, 0.0)),
                    thickness: 0.006,
                    points,
                    color: Some(rgba(palette::TARGET_MARK)),
                    ..LinePrimitive::default()
                });
            }
            entities.push(e);
        }
    }

    pub(super) fn scene(&mut self, t: u64, f: &FrameMsgs) -> SceneUpdate {
        let ts = Some(stamp(t));
        let entity = |id: String, metadata: Vec<KeyValuePair>| scene_entity(ts, id, metadata);
        let mut entities = Vec::new();
        if let Some(w) = &f.world {
            for r in w.robots.iter().chain(&w.opponents) {
                let team = Team::try_from(r.team).unwrap_or(Team::Unspecified);
                let Some(p) = r.observed else { continue };
                let names = Names::made(&mut self.names, r.team, r.robot_id);
                let (id, robot_id, mut label) = (names.robot.clone(), names.robot_id.clone(), names.label.clone());
                let side = team.name();
                let mut meta = vec![kv("robot_id", robot_id), kv("team", side.to_owned())];
                if team == Team::Home
                    && let Some((d, decided)) = self.labels.get(&r.robot_id)
                {
                    label.clone_from(decided);
                    meta.extend([kv("role", d.role.clone()), kv("state", d.next_state.clone()), kv("plan", d.plan.to_owned())]);
                }
                let mut e = entity(id, meta);
                e.cubes.push(robot_box(p, self.field.robot_size_mm, self.team_color(team)));
                e.arrows.push(ArrowPrimitive {
                    pose: Some(pose(p.x_mm, p.y_mm, self.field.robot_size_mm + 5.0, p.theta_rad)),
                    shaft_length: 0.05,
                    shaft_diameter: 0.008,
                    head_length: 0.025,
                    head_diameter: 0.02,
                    color: Some(rgba(palette::LABEL)),
                });
                e.texts.push(TextPrimitive {
                    pose: Some(pose(p.x_mm, p.y_mm, self.field.robot_size_mm + 60.0, 0.0)),
                    billboard: true,
                    font_size: 14.0,
                    scale_invariant: true,
                    color: Some(rgba(palette::LABEL)),
                    text: label,
                });
                entities.push(e);
            }
            if let Some(b) = w.ball.as_ref().and_then(|b| b.observed) {
                let mut e = entity("ball".to_owned(), Vec::new());
                e.spheres.push(ball_sphere(b.x_mm, b.y_mm, rgba(ORANGE)));
                entities.push(e);
            }
        }
        self.path_entities(ts, f, &mut entities);
        if let Some(truth) = &f.truth {
            // Matched by pose, not id: the estimator numbers the opponents
            // it tracks itself, and knows no heading for them, so their
            // truth shows where they face.
            let under_tracked = |team: i32, p: &crate::msg::v1::Pose2| {
                f.world.iter().flat_map(|w| w.robots.iter().chain(&w.opponents)).filter(|r| r.team == team).filter_map(|r| r.observed).any(|o| {
                    (o.x_mm - p.x_mm).hypot(o.y_mm - p.y_mm) <= TRUTH_SHOWN_MM && crate::geom::wrap_angle(o.theta_rad - p.theta_rad).abs() <= TRUTH_SHOWN_RAD
                })
            };
            for r in &truth.robots {
                let team = Team::try_from(r.team).unwrap_or(Team::Unspecified);
                let Some(p) = r.pose else { continue };
                if under_tracked(r.team, &p) {
                    continue;
                }
                let names = Names::made(&mut self.names, r.team, r.robot_id);
                let side = team.name();
                let mut e = entity(names.truth.clone(), vec![kv("robot_id", names.robot_id.clone()), kv("team", side.to_owned())]);
                e.cubes.push(robot_box(p, self.field.robot_size_mm, rgba(palette::TRUTH_FILL)));
                entities.push(e);
            }
            let tracked_ball = f.world.as_ref().and_then(|w| w.ball.as_ref()).and_then(|b| b.observed);
            if let Some(b) = truth.ball.as_ref().and_then(|b| b.position)
                && !tracked_ball.is_some_and(|o| (o.x_mm - b.x_mm).hypot(o.y_mm - b.y_mm) <= TRUTH_SHOWN_MM)
            {
                let mut e = entity("truth/ball".to_owned(), Vec::new());
                e.spheres.push(ball_sphere(b.x_mm, b.y_mm, rgba(palette::TRUTH_FILL)));
                entities.push(e);
            }
        }
        // Each frame replaces the whole scene: a robot no longer tracked
        // leaves it.
        SceneUpdate {
            deletions: vec![SceneEntityDeletion { timestamp: ts, r#type: scene_entity_deletion::Type::All as i32, id: String::new() }],
            entities,
        }
    }
}

/// A robot's box (`size_mm` a side, MiroSot's 75 mm) at its pose.
pub(super) fn robot_box(p: crate::msg::v1::Pose2, size_mm: f64, color: Color) -> CubePrimitive {
    let size = m(size_mm);
    CubePrimitive { pose: Some(pose(p.x_mm, p.y_mm, size_mm / 2.0, p.theta_rad)), size: Some(Vector3 { x: size, y: size, z: size }), color: Some(color) }
}

/// The ball, on the field at `x`, `y`.
fn ball_sphere(x_mm: f64, y_mm: f64, color: Color) -> SpherePrimitive {
    let d = m(BALL_DIAMETER_MM);
    SpherePrimitive { pose: Some(pose(x_mm, y_mm, BALL_DIAMETER_MM / 2.0, 0.0)), size: Some(Vector3 { x: d, y: d, z: d }), color: Some(color) }
}

/// The field: a dark surface and its white lines.
pub(super) fn layout(t: u64, field: &FieldGeometry) -> SceneUpdate {
    let lines = field.markings()
        .iter()
        .map(|strip| LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(pose(0.0, 0.0, 1.0, 0.0)),
            thickness: 0.01,
            scale_invariant: false,
            points: strip.iter().map(|&(x, y)| Point3 { x: m(x), y: m(y), z: 0.0 }).collect(),
            color: Some(rgba(WHITE)),
            ..LinePrimitive::default()
        })
        .collect();
    let (_, _, length, width) = field.extent(100.0);
    let surface = CubePrimitive {
        pose: Some(pose(0.0, 0.0, -2.5, 0.0)),
        size: Some(Vector3 { x: m(length), y: m(width), z: 0.005 }),
        color: Some(rgba(palette::SURFACE)),
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(stamp(t)),
            frame_id: FIELD_FRAME.to_owned(),
            id: "field".to_owned(),
            cubes: vec![surface],
            lines,
            ..SceneEntity::default()
        }],
    }
}
