//! The renderer state a shader reads through `state::NAME`, with the screen-space differentials
//! single-point `ddx`/`ddy` use.

use crate::value::Value;
use metasl_ir::{MAX_TEXTURE_SPACES, Module, StateVar};

/// Every state variable's value and its d/dx, d/dy differentials, indexed by [`StateVar::index`].
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    values: Vec<Value>,
    dx: Vec<Value>,
    dy: Vec<Value>,
}

fn f3(x: f32, y: f32, z: f32) -> Value {
    Value::Floats(vec![x, y, z])
}

fn per_space(v: Value) -> Value {
    Value::Array(vec![v; MAX_TEXTURE_SPACES as usize])
}

impl Default for State {
    /// An eye ray along -z hitting the plane z = 0 at the origin, facing the camera: normal and
    /// geometry normal (0, 0, 1), direction (0, 0, -1), origin (0, 0, 1), tangents along +x/+y,
    /// 640x480 image, IORs 1, importance 1, ray type "eye", shader "surface". Differentials are
    /// zero except `raster` (d/dx = (1, 0), d/dy = (0, 1)).
    fn default() -> State {
        let m = Module::default();
        let mut s = State {
            values: StateVar::ALL
                .iter()
                .map(|v| Value::zero(&v.ty(), &m))
                .collect(),
            dx: StateVar::ALL
                .iter()
                .map(|v| Value::zero(&v.ty(), &m))
                .collect(),
            dy: StateVar::ALL
                .iter()
                .map(|v| Value::zero(&v.ty(), &m))
                .collect(),
        };
        use StateVar as S;
        s.set(S::Normal, f3(0.0, 0.0, 1.0));
        s.set(S::GeometryNormal, f3(0.0, 0.0, 1.0));
        s.set(S::Direction, f3(0.0, 0.0, -1.0));
        s.set(S::Origin, f3(0.0, 0.0, 1.0));
        s.set(S::DotNd, Value::Float(-1.0));
        s.set(S::RayLength, Value::Float(1.0));
        s.set(S::AspectRatio, Value::Float(1.0));
        s.set(S::FocalLength, Value::Float(1.0));
        s.set(S::Aperture, Value::Float(1.0));
        s.set(S::NearClip, Value::Float(0.001));
        s.set(S::FarClip, Value::Float(1.0e6));
        s.set(S::ImageXResolution, Value::Int(640));
        s.set(S::ImageYResolution, Value::Int(480));
        s.set(S::Importance, Value::Float(1.0));
        s.set(S::IncidentIor, Value::Float(1.0));
        s.set(S::RefractedIor, Value::Float(1.0));
        s.set(S::ShutterClose, Value::Float(1.0));
        s.set(S::ShutterDuration, Value::Float(1.0));
        s.set(S::RayType, Value::String("eye".into()));
        s.set(S::RayShader, Value::String("surface".into()));
        s.set(S::TextureTangentU, per_space(f3(1.0, 0.0, 0.0)));
        s.set(S::TextureTangentV, per_space(f3(0.0, 1.0, 0.0)));
        s.set(S::TextureDu, per_space(f3(1.0, 0.0, 0.0)));
        s.set(S::TextureDv, per_space(f3(0.0, 1.0, 0.0)));
        s.set(
            S::TangentSpace,
            per_space(Value::Floats(vec![
                1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
            ])),
        );
        s.set_dx(S::Raster, Value::Floats(vec![1.0, 0.0]));
        s.set_dy(S::Raster, Value::Floats(vec![0.0, 1.0]));
        s
    }
}

impl State {
    /// The value of `v`.
    pub fn get(&self, v: StateVar) -> &Value {
        &self.values[v.index()]
    }

    /// d/dx of `v`.
    pub fn dx(&self, v: StateVar) -> &Value {
        &self.dx[v.index()]
    }

    /// d/dy of `v`.
    pub fn dy(&self, v: StateVar) -> &Value {
        &self.dy[v.index()]
    }

    /// Sets `v`. Panics if the value does not have `v.ty()` (a host bug, caught early).
    pub fn set(&mut self, v: StateVar, value: Value) {
        Self::check(v, &value);
        self.values[v.index()] = value;
    }

    /// Sets d/dx of `v`.
    pub fn set_dx(&mut self, v: StateVar, value: Value) {
        Self::check(v, &value);
        self.dx[v.index()] = value;
    }

    /// Sets d/dy of `v`.
    pub fn set_dy(&mut self, v: StateVar, value: Value) {
        Self::check(v, &value);
        self.dy[v.index()] = value;
    }

    fn check(v: StateVar, value: &Value) {
        assert!(
            value.has_type(&v.ty(), &Module::default()),
            "state::{} needs a {} value, got {value:?}",
            v.name(),
            v.ty()
        );
    }
}
