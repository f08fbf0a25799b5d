//! `[[region]]`: the shapes the fluids fill at the start.

use serde::{Deserialize, Serialize};

use crate::error::CaseError;

choice! {
    /// `region.shape`.
    pub enum ShapeKind {
        /// `lo`, `hi`.
        Box = "box",
        /// `center`, `radius`.
        Sphere = "sphere",
        /// `center` (of the flat face), `radius`: the upper half of a sphere, its flat face
        /// down, as a cup's gas at its release.
        Hemisphere = "hemisphere",
        /// `center`, `radii` (axis-aligned semi-axes).
        Ellipsoid = "ellipsoid",
        /// `center` (of the base), `radius`, `height`; axis along the vertical.
        Cylinder = "cylinder",
        /// `point`, `normal`: the points with (x - point) . normal <= 0.
        HalfSpace = "half_space",
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub fluid: String,
    /// "box" | "sphere" | "hemisphere" | "ellipsoid" | "cylinder" | "half_space"
    pub shape: ShapeKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lo: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hi: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Semi-axes of an ellipsoid [m], one per axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radii: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<Vec<f64>>,
}

impl ShapeKind {
    /// The keys a region of this shape takes.
    fn keys(self) -> &'static [&'static str] {
        match self {
            ShapeKind::Box => &["lo", "hi"],
            ShapeKind::Sphere | ShapeKind::Hemisphere => &["center", "radius"],
            ShapeKind::Ellipsoid => &["center", "radii"],
            ShapeKind::Cylinder => &["center", "radius", "height"],
            ShapeKind::HalfSpace => &["point", "normal"],
        }
    }
}

impl Region {
    /// Refuses a key that the region's shape does not take (`key`: "region[i]").
    fn check_keys(&self, key: &str) -> Result<(), CaseError> {
        let allowed = self.shape.keys();
        let present = [
            ("lo", self.lo.is_some()),
            ("hi", self.hi.is_some()),
            ("center", self.center.is_some()),
            ("radius", self.radius.is_some()),
            ("radii", self.radii.is_some()),
            ("height", self.height.is_some()),
            ("point", self.point.is_some()),
            ("normal", self.normal.is_some()),
        ];
        for (name, is) in present {
            if is && !allowed.contains(&name) {
                return Err(CaseError::Invalid {
                    key: format!("{key}.{name}"),
                    msg: format!(
                        "shape \"{}\" does not take `{name}` (it takes {})",
                        self.shape,
                        allowed.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }

    /// The resolved shape of region `i` of a `dim`-dimensional case.
    pub fn shape(&self, i: usize, dim: usize) -> Result<Shape, CaseError> {
        let key = format!("region[{i}]");
        let d = dim;
        let missing = |name: &str| CaseError::Invalid {
            key: format!("{key}.{name}"),
            msg: format!("shape \"{}\" needs `{name}`", self.shape),
        };
        let vec_of = |v: &Option<Vec<f64>>, name: &str| -> Result<Vec<f64>, CaseError> {
            match v {
                Some(v) if v.len() == d && v.iter().all(|x| x.is_finite()) => Ok(v.clone()),
                Some(v) => Err(CaseError::Invalid {
                    key: format!("{key}.{name}"),
                    msg: format!("needs {d} finite numbers, got {v:?}"),
                }),
                None => Err(missing(name)),
            }
        };
        let pos = |v: Option<f64>, name: &str| -> Result<f64, CaseError> {
            match v {
                Some(x) if x > 0.0 && x.is_finite() => Ok(x),
                Some(x) => Err(CaseError::Invalid {
                    key: format!("{key}.{name}"),
                    msg: format!("must be a positive length, got {x}"),
                }),
                None => Err(missing(name)),
            }
        };
        self.check_keys(&key)?;
        let shape = match self.shape {
            ShapeKind::Box => {
                let lo = vec_of(&self.lo, "lo")?;
                let hi = vec_of(&self.hi, "hi")?;
                if (0..d).any(|k| lo[k] >= hi[k]) {
                    return Err(CaseError::Invalid {
                        key: key.clone(),
                        msg: format!("box needs lo < hi on every axis, got lo {lo:?}, hi {hi:?}"),
                    });
                }
                Shape::Box { lo, hi }
            }
            ShapeKind::Sphere => Shape::Sphere {
                center: vec_of(&self.center, "center")?,
                radius: pos(self.radius, "radius")?,
            },
            ShapeKind::Hemisphere => Shape::Hemisphere {
                center: vec_of(&self.center, "center")?,
                radius: pos(self.radius, "radius")?,
            },
            ShapeKind::Ellipsoid => {
                let radii = vec_of(&self.radii, "radii")?;
                if radii.iter().any(|&x| x <= 0.0) {
                    return Err(CaseError::Invalid {
                        key: format!("{key}.radii"),
                        msg: format!("must all be positive lengths in m, got {radii:?}"),
                    });
                }
                Shape::Ellipsoid {
                    center: vec_of(&self.center, "center")?,
                    radii,
                }
            }
            ShapeKind::Cylinder => Shape::Cylinder {
                center: vec_of(&self.center, "center")?,
                radius: pos(self.radius, "radius")?,
                height: pos(self.height, "height")?,
            },
            ShapeKind::HalfSpace => {
                let normal = vec_of(&self.normal, "normal")?;
                if normal.iter().all(|x| *x == 0.0) {
                    return Err(CaseError::Invalid {
                        key: format!("{key}.normal"),
                        msg: "must not be the zero vector".into(),
                    });
                }
                Shape::HalfSpace {
                    point: vec_of(&self.point, "point")?,
                    normal,
                }
            }
        };
        Ok(shape)
    }
}

/// A region's shape, resolved and checked from the flat TOML table.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Box {
        lo: Vec<f64>,
        hi: Vec<f64>,
    },
    Sphere {
        center: Vec<f64>,
        radius: f64,
    },
    /// The half of a sphere above its centre along the vertical: `center` is the centre of
    /// the flat face, which faces down.
    Hemisphere {
        center: Vec<f64>,
        radius: f64,
    },
    /// Axis-aligned semi-axes.
    Ellipsoid {
        center: Vec<f64>,
        radii: Vec<f64>,
    },
    /// Axis along the vertical; `center` is the centre of the base.
    Cylinder {
        center: Vec<f64>,
        radius: f64,
        height: f64,
    },
    /// Points with (x - point) . normal <= 0.
    HalfSpace {
        point: Vec<f64>,
        normal: Vec<f64>,
    },
}

impl Shape {
    pub fn contains(&self, x: &[f64]) -> bool {
        let d = x.len();
        match self {
            Shape::Box { lo, hi } => (0..d).all(|k| x[k] >= lo[k] && x[k] <= hi[k]),
            Shape::Sphere { center, radius } => {
                (0..d).map(|k| (x[k] - center[k]).powi(2)).sum::<f64>() <= radius * radius
            }
            Shape::Hemisphere { center, radius } => {
                x[d - 1] >= center[d - 1]
                    && (0..d).map(|k| (x[k] - center[k]).powi(2)).sum::<f64>() <= radius * radius
            }
            Shape::Ellipsoid { center, radii } => {
                (0..d)
                    .map(|k| ((x[k] - center[k]) / radii[k]).powi(2))
                    .sum::<f64>()
                    <= 1.0
            }
            Shape::Cylinder {
                center,
                radius,
                height,
            } => {
                let v = d - 1;
                let r2: f64 = (0..v).map(|k| (x[k] - center[k]).powi(2)).sum();
                r2 <= radius * radius && x[v] >= center[v] && x[v] <= center[v] + height
            }
            Shape::HalfSpace { point, normal } => {
                (0..d).map(|k| (x[k] - point[k]) * normal[k]).sum::<f64>() <= 0.0
            }
        }
    }

    /// Axis-aligned bounding box, clipped to the domain.
    pub fn bounds(&self, dlo: &[f64], dhi: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d = dlo.len();
        match self {
            Shape::Box { lo, hi } => (
                (0..d).map(|k| lo[k].max(dlo[k])).collect(),
                (0..d).map(|k| hi[k].min(dhi[k])).collect(),
            ),
            Shape::Sphere { center, radius } => (
                (0..d).map(|k| (center[k] - radius).max(dlo[k])).collect(),
                (0..d).map(|k| (center[k] + radius).min(dhi[k])).collect(),
            ),
            Shape::Hemisphere { center, radius } => (
                (0..d)
                    .map(|k| {
                        let below = if k == d - 1 { 0.0 } else { *radius };
                        (center[k] - below).max(dlo[k])
                    })
                    .collect(),
                (0..d).map(|k| (center[k] + radius).min(dhi[k])).collect(),
            ),
            Shape::Ellipsoid { center, radii } => (
                (0..d).map(|k| (center[k] - radii[k]).max(dlo[k])).collect(),
                (0..d).map(|k| (center[k] + radii[k]).min(dhi[k])).collect(),
            ),
            Shape::Cylinder {
                center,
                radius,
                height,
            } => {
                let v = d - 1;
                let lo = (0..d)
                    .map(|k| {
                        if k == v {
                            center[k]
                        } else {
                            center[k] - radius
                        }
                        .max(dlo[k])
                    })
                    .collect();
                let hi = (0..d)
                    .map(|k| {
                        if k == v {
                            center[k] + height
                        } else {
                            center[k] + radius
                        }
                        .min(dhi[k])
                    })
                    .collect();
                (lo, hi)
            }
            Shape::HalfSpace { .. } => (dlo.to_vec(), dhi.to_vec()),
        }
    }
}
