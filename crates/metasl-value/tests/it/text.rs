//! The text form: every kind of value formats to MetaSL constructor syntax and reads back to the
//! same text; NaN, broadcast, flags and malformed input.

use metasl_ir::{Module, Scalar, Type};
use metasl_value::{Value, format_value, parse_value};

#[test]
fn text_form_round_trips() {
    let m = Module::default();
    let cases: Vec<(Value, Type, &str)> = vec![
        (
            Value::Floats(vec![1.0, 0.5, -2.0]),
            Type::FLOAT3,
            "float3(1, 0.5, -2)",
        ),
        (
            Value::Ints(vec![3, -1]),
            Type::Vector(Scalar::Int, 2),
            "int2(3, -1)",
        ),
        (
            Value::Bools(vec![true, false, true]),
            Type::Vector(Scalar::Bool, 3),
            "bool3(true, false, true)",
        ),
        (
            Value::Floats(vec![1.0, 0.0, 0.0, 1.0]),
            Type::Color,
            "Color(1, 0, 0, 1)",
        ),
        (
            Value::Floats(vec![0.25, 0.5, 1.0]),
            Type::Color3,
            "Color3(0.25, 0.5, 1)",
        ),
        (
            Value::Floats(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            Type::Matrix(Scalar::Float, 2, 3),
            "float2x3(1, 2, 3, 4, 5, 6)",
        ),
        (
            Value::Floats(vec![0.5; 41]),
            Type::Spectrum,
            "Spectrum(0.5)",
        ),
        (
            Value::Array(vec![
                Value::Float(1.0),
                Value::Float(2.0),
                Value::Float(3.0),
            ]),
            Type::array(Type::FLOAT, Some(3)),
            "float[3](1, 2, 3)",
        ),
        (Value::Float(0.25), Type::FLOAT, "0.25"),
        (Value::Float(0.1), Type::FLOAT, "0.1"),
        (Value::Float(-0.0), Type::FLOAT, "-0"),
        (Value::Float(f32::INFINITY), Type::FLOAT, "inf"),
        (Value::Float(f32::NEG_INFINITY), Type::FLOAT, "-inf"),
        (Value::Int(7), Type::INT, "7"),
        (Value::Bool(true), Type::BOOL, "true"),
        (Value::Double(0.1), Type::DOUBLE, "0.1"),
        (
            Value::String("a \"b\"".into()),
            Type::String,
            "\"a \\\"b\\\"\"",
        ),
    ];
    for (v, ty, text) in cases {
        assert_eq!(format_value(&v, &ty, &m), text);
        let back = parse_value(text, &ty, &m).unwrap();
        assert_eq!(format_value(&back, &ty, &m), text, "round trip of {text}");
        assert!(back.has_type(&ty, &m));
    }
    let nan = parse_value("NaN", &Type::FLOAT, &m).unwrap();
    assert!(matches!(nan, Value::Float(x) if x.is_nan()));
    assert_eq!(format_value(&nan, &Type::FLOAT, &m), "NaN");
    let mut ramp: Vec<f32> = (0..41).map(|i| i as f32 / 40.0).collect();
    ramp[3] = f32::NAN;
    let text = format_value(&Value::Floats(ramp.clone()), &Type::Spectrum, &m);
    assert!(text.starts_with("Spectrum(0, 0.025, 0.05, NaN,"), "{text}");
    let back = parse_value(&text, &Type::Spectrum, &m).unwrap();
    assert_eq!(format_value(&back, &Type::Spectrum, &m), text);
    assert_eq!(
        parse_value("float3(2)", &Type::FLOAT3, &m).unwrap(),
        Value::Floats(vec![2.0; 3])
    );
    assert_eq!(
        parse_value(
            "bsdf::diffuse | bsdf::glossy_reflection",
            &Type::BsdfComponents,
            &m
        )
        .unwrap(),
        Value::BsdfComponents(11)
    );
    assert!(parse_value("float3(1, 2)", &Type::FLOAT3, &m).is_err());
    assert!(parse_value("float2(1, 2, 3)", &Type::FLOAT3, &m).is_err());
    assert!(parse_value("int2(1, 2) x", &Type::Vector(Scalar::Int, 2), &m).is_err());
}
