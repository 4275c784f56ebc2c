//! Typed indices into the module's and functions' vectors.
//!
//! Plain `u32` newtypes rather than generic handles: the IR is small and serialisable by eye, and a
//! validated module guarantees every id is in range.

macro_rules! id {
    ($(#[$doc:meta] $name:ident),* $(,)?) => {$(
        #[$doc]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(pub u32);

        impl $name {
            /// The index as `usize`.
            pub fn index(self) -> usize {
                self.0 as usize
            }
        }
    )*};
}

id! {
    /// Index into `Module::structs`.
    StructId,
    /// Index into `Module::enums`.
    EnumId,
    /// Index into `Module::functions`.
    FunctionId,
    /// Index into `Module::globals`.
    GlobalId,
    /// Index into `Module::shaders`.
    ShaderId,
    /// Index into `Shader::vars` of the shader a method belongs to.
    ShaderVarId,
    /// Index into `Function::locals`.
    LocalId,
    /// Index into `Function::exprs`.
    ExprId,
}
