//! State variables (`state::NAME`), spectrum constants and `bsdf::NAME` flag constants.
//!
//! The list is the surface-shader set of the research notes section 6.2; other shader types read
//! subsets of it. Per-texture-space variables are arrays of [`MAX_TEXTURE_SPACES`] entries.

pub use crate::types::SPECTRUM_SAMPLES;
use crate::types::{Scalar, Type};

/// Lower end of the visible range in nanometres (dialect section 6).
pub const WAVELENGTH_MIN: f32 = 380.0;
/// Upper end of the visible range in nanometres.
pub const WAVELENGTH_MAX: f32 = 780.0;
/// Number of texture spaces the state carries.
pub const MAX_TEXTURE_SPACES: u32 = 4;

/// The wavelength in nm of spectrum sample `i`.
pub fn sample_wavelength(i: usize) -> f32 {
    WAVELENGTH_MIN + (WAVELENGTH_MAX - WAVELENGTH_MIN) * i as f32 / (SPECTRUM_SAMPLES - 1) as f32
}

macro_rules! state_vars {
    ($($(#[$doc:meta])* $var:ident = $name:literal : $ty:expr),* $(,)?) => {
        /// A state variable, read with `Expr::State`.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum StateVar {
            $($(#[$doc])* $var,)*
        }

        impl StateVar {
            /// Every state variable, in declaration order (engines index state storage with
            /// [`StateVar::index`]).
            pub const ALL: &'static [StateVar] = &[$(StateVar::$var,)*];

            /// The MetaSL name (`state::NAME`).
            pub fn name(self) -> &'static str {
                match self { $(StateVar::$var => $name,)* }
            }

            /// The variable's type.
            pub fn ty(self) -> Type {
                match self { $(StateVar::$var => $ty,)* }
            }
        }
    };
}

fn per_space(elem: Type) -> Type {
    Type::array(elem, Some(MAX_TEXTURE_SPACES))
}

state_vars! {
    /// Current frame number.
    AnimationFrame = "animation_frame": Type::INT,
    /// Time of the current sample in seconds.
    AnimationTime = "animation_time": Type::FLOAT,
    /// Camera aperture.
    Aperture = "aperture": Type::FLOAT,
    /// Pixel aspect ratio (w/h).
    AspectRatio = "aspect_ratio": Type::FLOAT,
    /// The ray hit the back side; `normal` and `geometry_normal` are then inverted.
    Backside = "backside": Type::BOOL,
    /// Camera plane offset in pixels.
    CameraOffset = "camera_offset": Type::FLOAT2,
    /// Unit ray direction.
    Direction = "direction": Type::FLOAT3,
    /// Distance from the camera to the focal plane.
    DofFocus = "dof_focus": Type::FLOAT,
    /// Depth-of-field radius.
    DofRadius = "dof_radius": Type::FLOAT,
    /// `dot(normal, direction)`.
    DotNd = "dot_nd": Type::FLOAT,
    /// Far clipping distance.
    FarClip = "far_clip": Type::FLOAT,
    /// Near clipping distance.
    NearClip = "near_clip": Type::FLOAT,
    /// Camera focal length.
    FocalLength = "focal_length": Type::FLOAT,
    /// Geometric normal, unit length.
    GeometryNormal = "geometry_normal": Type::FLOAT3,
    /// Image width in pixels.
    ImageXResolution = "image_x_resolution": Type::INT,
    /// Image height in pixels.
    ImageYResolution = "image_y_resolution": Type::INT,
    /// Effect on the final pixel, 0..1.
    Importance = "importance": Type::FLOAT,
    /// IOR of the medium containing the incident ray.
    IncidentIor = "incident_ior": Type::FLOAT,
    /// The ray is inside the volume bounded by the surface.
    Inside = "inside": Type::BOOL,
    /// Tangential motion vector.
    Motion = "motion": Type::FLOAT3,
    /// Shading normal, unit length.
    Normal = "normal": Type::FLOAT3,
    /// Ray origin.
    Origin = "origin": Type::FLOAT3,
    /// All eye rays are parallel.
    Orthographic = "orthographic": Type::BOOL,
    /// Parametric surface uv.
    ParametricUv = "parametric_uv": Type::FLOAT2,
    /// Intersection point.
    Position = "position": Type::FLOAT3,
    /// Raster coordinates of the fragment.
    Raster = "raster": Type::FLOAT2,
    /// Length of the ray from origin to position.
    RayLength = "ray_length": Type::FLOAT,
    /// Type of the current shader (`surface`, `volume`, `light`, ...).
    RayShader = "ray_shader": Type::String,
    /// Type of the current ray (`eye`, `reflect`, `shadow`, ...).
    RayType = "ray_type": Type::String,
    /// IOR of the medium the ray refracts into.
    RefractedIor = "refracted_ior": Type::FLOAT,
    /// Shutter open time (s).
    ShutterOpen = "shutter_open": Type::FLOAT,
    /// Shutter close time (s).
    ShutterClose = "shutter_close": Type::FLOAT,
    /// `shutter_close - shutter_open`.
    ShutterDuration = "shutter_duration": Type::FLOAT,
    /// 0 at shutter open ... 1 at close.
    ShutterPosition = "shutter_position": Type::FLOAT,
    /// Time within the shutter interval (0 at open).
    ShutterTime = "shutter_time": Type::FLOAT,
    /// Crop-window bottom margin (px).
    WindowBottom = "window_bottom": Type::INT,
    /// Crop-window left margin (px).
    WindowLeft = "window_left": Type::INT,
    /// Crop-window right margin (px).
    WindowRight = "window_right": Type::INT,
    /// Crop-window top margin (px).
    WindowTop = "window_top": Type::INT,
    /// Texture coordinates, one per texture space.
    TextureCoordinate = "texture_coordinate": per_space(Type::FLOAT4),
    /// Tangent space per texture space: rows are tangent_u, tangent_v and the normal.
    TangentSpace = "tangent_space": per_space(Type::Matrix(Scalar::Float, 3, 3)),
    /// Un-normalised surface derivative with respect to u, per texture space.
    TextureDu = "texture_du": per_space(Type::FLOAT3),
    /// Un-normalised surface derivative with respect to v, per texture space.
    TextureDv = "texture_dv": per_space(Type::FLOAT3),
    /// Unit tangent towards +u, per texture space (alias `texture_tangent`, MetaSL 1.0).
    TextureTangentU = "texture_tangent_u": per_space(Type::FLOAT3),
    /// Unit bitangent towards +v, per texture space (alias `texture_binormal`).
    TextureTangentV = "texture_tangent_v": per_space(Type::FLOAT3),
}

impl StateVar {
    /// Looks up a MetaSL name, including the aliases `texture_tangent` and `texture_binormal`.
    pub fn from_name(name: &str) -> Option<StateVar> {
        match name {
            "texture_tangent" => Some(StateVar::TextureTangentU),
            "texture_binormal" => Some(StateVar::TextureTangentV),
            _ => StateVar::ALL.iter().copied().find(|v| v.name() == name),
        }
    }

    /// Position in [`StateVar::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Whether the variable holds one entry per texture space.
    pub fn is_array(self) -> bool {
        matches!(self.ty(), Type::Array(..))
    }
}

/// `Bsdf_components` flag values (dialect section 7).
pub mod bsdf {
    /// No component.
    pub const NO_COMPONENTS: u32 = 0;
    /// Diffuse reflection.
    pub const DIFFUSE_REFLECTION: u32 = 1;
    /// Glossy reflection.
    pub const GLOSSY_REFLECTION: u32 = 2;
    /// Specular reflection.
    pub const SPECULAR_REFLECTION: u32 = 4;
    /// Diffuse transmission.
    pub const DIFFUSE_TRANSMISSION: u32 = 8;
    /// Glossy transmission.
    pub const GLOSSY_TRANSMISSION: u32 = 16;
    /// Specular transmission.
    pub const SPECULAR_TRANSMISSION: u32 = 32;
    /// All reflection components.
    pub const REFLECTION: u32 = 7;
    /// All transmission components.
    pub const TRANSMISSION: u32 = 56;
    /// Diffuse reflection and transmission.
    pub const DIFFUSE: u32 = 9;
    /// Glossy reflection and transmission.
    pub const GLOSSY: u32 = 18;
    /// Specular reflection and transmission.
    pub const SPECULAR: u32 = 36;
    /// Every component.
    pub const ALL_COMPONENTS: u32 = 63;

    /// Every `bsdf::NAME` with its value, as written in MetaSL.
    pub const FLAGS: &[(&str, u32)] = &[
        ("no_components", NO_COMPONENTS),
        ("diffuse_reflection", DIFFUSE_REFLECTION),
        ("glossy_reflection", GLOSSY_REFLECTION),
        ("specular_reflection", SPECULAR_REFLECTION),
        ("diffuse_transmission", DIFFUSE_TRANSMISSION),
        ("glossy_transmission", GLOSSY_TRANSMISSION),
        ("specular_transmission", SPECULAR_TRANSMISSION),
        ("reflection", REFLECTION),
        ("transmission", TRANSMISSION),
        ("diffuse", DIFFUSE),
        ("glossy", GLOSSY),
        ("specular", SPECULAR),
        ("all_components", ALL_COMPONENTS),
    ];

    /// The value of `bsdf::NAME`.
    pub fn flag(name: &str) -> Option<u32> {
        FLAGS.iter().find(|(n, _)| *n == name).map(|&(_, v)| v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for &v in StateVar::ALL {
            assert_eq!(StateVar::from_name(v.name()), Some(v));
            assert_eq!(StateVar::ALL[v.index()], v);
        }
        assert_eq!(
            StateVar::from_name("texture_tangent"),
            Some(StateVar::TextureTangentU)
        );
        assert_eq!(StateVar::from_name("nope"), None);
        assert_eq!(StateVar::TextureCoordinate.ty().to_string(), "float4[4]");
        assert_eq!(StateVar::RayType.ty(), Type::String);
        assert!(StateVar::TangentSpace.is_array() && !StateVar::Normal.is_array());
    }

    #[test]
    fn spectrum_grid_and_flags() {
        assert_eq!(sample_wavelength(0), WAVELENGTH_MIN);
        assert_eq!(sample_wavelength(SPECTRUM_SAMPLES - 1), WAVELENGTH_MAX);
        assert_eq!(sample_wavelength(1), 390.0);
        use bsdf::*;
        assert_eq!(
            REFLECTION,
            DIFFUSE_REFLECTION | GLOSSY_REFLECTION | SPECULAR_REFLECTION
        );
        assert_eq!(
            TRANSMISSION,
            DIFFUSE_TRANSMISSION | GLOSSY_TRANSMISSION | SPECULAR_TRANSMISSION
        );
        assert_eq!(ALL_COMPONENTS, REFLECTION | TRANSMISSION);
        assert_eq!(DIFFUSE | GLOSSY | SPECULAR, ALL_COMPONENTS);
        assert_eq!(flag("glossy"), Some(18));
        assert_eq!(flag("bogus"), None);
    }
}
