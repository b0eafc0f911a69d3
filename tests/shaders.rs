//! The residue shader, assembled exactly as the GPU backend compiles it
//! (`eval::gpu::shader_source`), parsed and validated by naga (the naga wgpu 30 uses) for every
//! (nh, N) the backend accepts at nf = 1 and for nf = 2 and larger numbers of interfaces at a
//! few (nh, N) up to the kernel's limit, with the capabilities of the features it requests. Any parse or
//! validation error fails the test, with naga's report. Needs no adapter.
#![cfg(feature = "gpu")]

use naga::valid::{Capabilities, ValidationFlags, Validator};
use stickslip::eval::gpu::{
    bind_group_layout_entries, shader_source, ENTRY_POINT, MAX_SAMPLES, MAX_UNKNOWNS,
    REQUIRED_FEATURES, WORKGROUP,
};
use stickslip::HbmSettings;

/// The naga capabilities wgpu grants a device with `REQUIRED_FEATURES`: only the features that
/// change what a shader may use are mapped; any other requested feature fails here, so that a
/// new one is mapped before the shader may rely on it.
fn capabilities(features: wgpu::Features) -> Capabilities {
    let mapped = [
        (wgpu::Features::SHADER_F64, Capabilities::FLOAT64),
        (wgpu::Features::SHADER_F16, Capabilities::SHADER_FLOAT16),
        (wgpu::Features::IMMEDIATES, Capabilities::IMMEDIATES),
    ];
    let mut caps = Capabilities::empty();
    let mut rest = features;
    for (feature, cap) in mapped {
        if features.contains(feature) {
            caps |= cap;
            rest.remove(feature);
        }
    }
    assert!(
        rest.is_empty(),
        "the backend requests {rest:?}: map it to naga capabilities in tests/shaders.rs"
    );
    caps
}

/// Parses and validates one assembled source; naga's report on failure.
fn validate(source: &str) -> Result<naga::Module, String> {
    let module = naga::front::wgsl::parse_str(source).map_err(|e| e.emit_to_string(source))?;
    Validator::new(ValidationFlags::all(), capabilities(REQUIRED_FEATURES))
        .validate(&module)
        .map_err(|e| e.emit_to_string(source))?;
    Ok(module)
}

/// Every (nh, N) that `HbmSettings` allows and the GPU backend takes (N a power of two up to
/// `MAX_SAMPLES`).
fn backend_sizes() -> Vec<(usize, usize)> {
    let mut sizes = Vec::new();
    let mut samples = 1;
    while samples <= MAX_SAMPLES {
        for harmonics in 1..=samples {
            if HbmSettings::new(harmonics, samples).is_ok() {
                sizes.push((harmonics, samples));
            }
        }
        samples *= 2;
    }
    sizes
}

#[test]
fn residue_shader_validates_for_every_size_the_backend_takes() {
    let sizes = backend_sizes();
    assert!(
        sizes.contains(&(12, 256)) && sizes.contains(&(1, 8)),
        "the paper's (12, 256) and the smallest case are among {} sizes",
        sizes.len()
    );
    for &(harmonics, samples) in &sizes {
        let source = shader_source(harmonics, samples, 1);
        if let Err(report) = validate(&source) {
            panic!("residue.wgsl at nh = {harmonics}, N = {samples}:\n{report}");
        }
    }
}

/// nf = 1, 2, 3 and 8 interfaces at small, the paper's and large (nh, N), and the largest nf
/// the kernel takes ([`MAX_UNKNOWNS`] unknowns nf·(2nh + 1) per point) at a few nh, up to
/// nf = 64 (the most clutches the settings allow).
#[test]
fn residue_shader_validates_for_several_interfaces() {
    let mut cases = Vec::new();
    for (nh, n) in [(1, 8), (5, 64), (12, 256), (24, 1024)] {
        for nf in [1, 2, 3, 8] {
            cases.push((nh, n, nf));
        }
    }
    for (nh, n) in [(7, 32), (12, 256), (255, 2048)] {
        cases.push((nh, n, (MAX_UNKNOWNS / (2 * nh + 1)).min(64)));
    }
    assert!(cases.contains(&(7, 32, 64)) && cases.contains(&(255, 2048, 2)));
    for (harmonics, samples, interfaces) in cases {
        assert!(HbmSettings::new(harmonics, samples).is_ok());
        assert!(interfaces * (2 * harmonics + 1) <= MAX_UNKNOWNS);
        let source = shader_source(harmonics, samples, interfaces);
        if let Err(report) = validate(&source) {
            panic!("residue.wgsl at nh = {harmonics}, N = {samples}, nf = {interfaces}:\n{report}");
        }
    }
}

/// The entry point the pipeline names, its workgroup size the dispatch counts with, and the
/// resources it declares match the backend's bind group layout, binding for binding.
#[test]
fn residue_entry_point_and_bindings_match_the_backend() {
    let source = shader_source(12, 256, 2);
    let module = validate(&source).unwrap_or_else(|report| panic!("{report}"));
    let entry = module
        .entry_points
        .iter()
        .find(|e| e.name == ENTRY_POINT)
        .unwrap_or_else(|| panic!("no entry point {ENTRY_POINT} in residue.wgsl"));
    assert_eq!(entry.stage, naga::ShaderStage::Compute);
    assert_eq!(entry.workgroup_size, [WORKGROUP as u32, 1, 1]);

    let mut declared: Vec<(u32, String)> = module
        .global_variables
        .iter()
        .filter_map(|(_, var)| {
            let binding = var.binding.as_ref()?;
            assert_eq!(binding.group, 0, "{:?} outside group 0", var.name);
            let kind = match var.space {
                naga::AddressSpace::Uniform => "uniform".to_string(),
                naga::AddressSpace::Storage { access } => {
                    if access.contains(naga::StorageAccess::STORE) {
                        "storage read_write".to_string()
                    } else {
                        "storage read".to_string()
                    }
                }
                other => format!("{other:?}"),
            };
            Some((binding.binding, kind))
        })
        .collect();
    declared.sort();
    let expected: Vec<(u32, String)> = bind_group_layout_entries()
        .iter()
        .map(|entry| {
            let kind = match entry.ty {
                wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    ..
                } => "uniform".to_string(),
                wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only },
                    ..
                } => if read_only {
                    "storage read"
                } else {
                    "storage read_write"
                }
                .to_string(),
                ref other => format!("{other:?}"),
            };
            (entry.binding, kind)
        })
        .collect();
    assert_eq!(declared, expected);
}

/// A broken shader is caught at both stages, so the check is not vacuous: a syntax error by
/// the parser, and f64 arithmetic (which the parser takes) by the validator, as the backend
/// requests no `SHADER_F64` (f64 on the device is not portable: garbage on lavapipe).
#[test]
fn a_shader_error_fails_validation() {
    let source = shader_source(12, 256, 1);
    let syntax = source.replace("fn residue(", "fn residue(,");
    assert!(validate(&syntax).is_err(), "a syntax error went through");
    let wide = format!("{source}\nfn widen(x: f32) -> f64 {{ return f64(x) * 2.0lf; }}\n");
    assert!(
        naga::front::wgsl::parse_str(&wide).is_ok(),
        "the parser takes f64"
    );
    let report = validate(&wide).expect_err("f64 without SHADER_F64 went through");
    assert!(
        report.contains("FLOAT64"),
        "naga names the capability: {report}"
    );
}
