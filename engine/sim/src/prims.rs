//! What the renderer draws of each thing of the simulated world: furniture, objects, doors and
//! the elevators' doors and signs, as boxes and cylinders ([`Prim`]s) with their markings.

use crate::render::{Marking, Prim, PrimShape};
use crate::world::{ShapeKind, SimDoor, SimFurniture, SimObject, SimStop};
use bumble_geom::Pose2;
use nalgebra::{Point2, Vector2};

impl SimFurniture {
    /// What the renderer draws of it: a table or desk as a top on four legs, else a box.
    pub(crate) fn prims(&self, out: &mut Vec<Prim>) {
        let f = self;
        let [w, d, h] = f.size_m;
        if f.kind == "table" || f.kind == "desk" {
            let top = 0.04_f64.min(h);
            out.push(Prim {
                instance: f.instance,
                shape: PrimShape::Box {
                    center: f.center,
                    yaw_rad: f.yaw_rad,
                    size_m: [w, d, top],
                    z0_m: h - top,
                },
                color: f.color,
                marking: None,
            });
            let frame = Pose2::new(f.center[0], f.center[1], f.yaw_rad);
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let p = frame
                    .transform_point(Point2::new(sx * (w / 2.0 - 0.05), sy * (d / 2.0 - 0.05)));
                out.push(Prim {
                    instance: f.instance,
                    shape: PrimShape::Box {
                        center: [p.x, p.y],
                        yaw_rad: f.yaw_rad,
                        size_m: [0.05, 0.05, h - top],
                        z0_m: 0.0,
                    },
                    color: scale(f.color, 0.7),
                    marking: None,
                });
            }
        } else {
            out.push(Prim {
                instance: f.instance,
                shape: PrimShape::Box {
                    center: f.center,
                    yaw_rad: f.yaw_rad,
                    size_m: f.size_m,
                    z0_m: 0.0,
                },
                color: f.color,
                marking: None,
            });
        }
    }
}

fn scale(c: [u8; 3], k: f64) -> [u8; 3] {
    [
        (f64::from(c[0]) * k) as u8,
        (f64::from(c[1]) * k) as u8,
        (f64::from(c[2]) * k) as u8,
    ]
}

impl SimObject {
    /// What the renderer draws of it (not when held: the gripper hides it).
    pub(crate) fn prims(&self, out: &mut Vec<Prim>) {
        let o = self;
        let [w, d, h] = o.size_m;
        let c = [o.pose.x_m, o.pose.y_m];
        let marking = o.label.clone().map(Marking::Text);
        if o.category == "chair" && h > 0.3 {
            let frame = o.pose;
            let seat_z = (h * 0.5).min(0.48);
            out.push(Prim {
                instance: o.instance,
                shape: PrimShape::Box {
                    center: c,
                    yaw_rad: o.pose.yaw_rad,
                    size_m: [w, d, 0.06],
                    z0_m: seat_z - 0.06,
                },
                color: o.color,
                marking: None,
            });
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let p = frame
                    .transform_point(Point2::new(sx * (w / 2.0 - 0.03), sy * (d / 2.0 - 0.03)));
                out.push(Prim {
                    instance: o.instance,
                    shape: PrimShape::Box {
                        center: [p.x, p.y],
                        yaw_rad: o.pose.yaw_rad,
                        size_m: [0.04, 0.04, seat_z - 0.06],
                        z0_m: 0.0,
                    },
                    color: [60, 60, 60],
                    marking: None,
                });
            }
            let back = frame.transform_point(Point2::new(-w / 2.0 + 0.03, 0.0));
            out.push(Prim {
                instance: o.instance,
                shape: PrimShape::Box {
                    center: [back.x, back.y],
                    yaw_rad: o.pose.yaw_rad,
                    size_m: [0.05, d, h - seat_z],
                    z0_m: seat_z,
                },
                color: scale(o.color, 0.85),
                marking: None,
            });
            return;
        }
        let shape = match o.shape {
            ShapeKind::Box => PrimShape::Box {
                center: c,
                yaw_rad: o.pose.yaw_rad,
                size_m: [w, d, h],
                z0_m: o.base_z_m,
            },
            ShapeKind::Cylinder => PrimShape::Cylinder {
                center: c,
                radius_m: w / 2.0,
                z0_m: o.base_z_m,
                height_m: h,
            },
        };
        out.push(Prim {
            instance: o.instance,
            shape,
            color: o.color,
            marking,
        });
        if o.category == "marker" && o.shape == ShapeKind::Cylinder {
            // a cap in the ink's colour on a white barrel reads as a marker
            out.push(Prim {
                instance: o.instance,
                shape: PrimShape::Cylinder {
                    center: c,
                    radius_m: w / 2.0 + 0.002,
                    z0_m: o.base_z_m + h * 0.72,
                    height_m: h * 0.28,
                },
                color: scale(o.color, 0.8),
                marking: None,
            });
        }
    }
}

impl SimDoor {
    /// What the renderer draws of it, seen from `viewer` (an open door swung aside).
    pub(crate) fn prims(&self, viewer: Point2<f64>, out: &mut Vec<Prim>) {
        let d = self;
        let wood = [150, 100, 60];
        let (a, b) = match d.open_leaf {
            Some((h, e)) if !d.closed => (h, e),
            _ => (d.a, d.b),
        };
        let v = b - a;
        let len = v.norm();
        if len < 1e-3 {
            return;
        }
        let yaw = v.y.atan2(v.x);
        let mid = nalgebra::center(&a, &b);
        out.push(Prim {
            instance: d.instance,
            shape: PrimShape::Box {
                center: [mid.x, mid.y],
                yaw_rad: yaw,
                size_m: [len, 0.045, 2.05],
                z0_m: 0.0,
            },
            color: wood,
            marking: None,
        });
        // lintel over the opening (the map is free there, the wall above the door is not)
        let dm = nalgebra::center(&d.a, &d.b);
        let dv = d.b - d.a;
        out.push(Prim {
            instance: crate::render::INSTANCE_WALL,
            shape: PrimShape::Box {
                center: [dm.x, dm.y],
                yaw_rad: dv.y.atan2(dv.x),
                size_m: [dv.norm(), 0.1, 2.5 - 2.1],
                z0_m: 2.1,
            },
            color: [220, 215, 200],
            marking: None,
        });
        if d.closed {
            // the push plate sits on the side the correct arm pushes, seen from the viewer
            let (side_end, _) = d.end_on_side(viewer, d.opens_with);
            let p = side_end + (mid - side_end).normalize() * 0.12;
            let n = Vector2::new(-v.y, v.x).normalize();
            let towards = if n.dot(&(viewer - mid)) > 0.0 { n } else { -n };
            let h = p + towards * 0.04;
            out.push(Prim {
                instance: d.instance,
                shape: PrimShape::Box {
                    center: [h.x, h.y],
                    yaw_rad: yaw,
                    size_m: [0.05, 0.05, 0.3],
                    z0_m: 0.9,
                },
                color: [200, 200, 205],
                marking: None,
            });
        }
    }
}

impl SimStop {
    /// What the renderer draws of an elevator's stop: its doors, the lintel and the sign.
    pub(crate) fn prims(&self, out: &mut Vec<Prim>) {
        let s = self;
        let across = Vector2::new(-s.normal.y, s.normal.x);
        let yaw = across.y.atan2(across.x);
        let hw = s.half_width_m;
        for sign in [-1.0, 1.0] {
            let c = s.door + across * (sign * (hw / 2.0 + 0.005));
            out.push(Prim {
                instance: s.door_instance,
                shape: PrimShape::Box {
                    center: [c.x, c.y],
                    yaw_rad: yaw,
                    size_m: [hw - 0.01, 0.06, 2.1],
                    z0_m: 0.0,
                },
                color: [182, 188, 196],
                marking: None,
            });
        }
        out.push(Prim {
            instance: crate::render::INSTANCE_WALL,
            shape: PrimShape::Box {
                center: [s.door.x, s.door.y],
                yaw_rad: yaw,
                size_m: [2.0 * hw, 0.1, 0.4],
                z0_m: 2.1,
            },
            color: [220, 215, 200],
            marking: None,
        });
        // the sign sits on the doors at camera height: a head tilted down never sees above them
        let sign = s.door + s.normal * 0.045;
        out.push(Prim {
            instance: s.sign_instance,
            shape: PrimShape::Box {
                center: [sign.x, sign.y],
                yaw_rad: yaw,
                size_m: [(2.0 * hw).min(1.0) * 0.9, 0.02, 0.16],
                z0_m: 1.12,
            },
            color: [25, 45, 110],
            marking: Some(Marking::Text("ELEVATOR".into())),
        });
    }
}
