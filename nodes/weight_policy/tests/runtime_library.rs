//! A file that is not an ONNX Runtime library: a typed error, not a panic, and the process can
//! still load the right one afterwards. Its own test binary, because the library is loaded
//! once per process (the other tests load the right one first).

use std::path::Path;
use swan_weight_policy::{Policy, PolicyError, loaded_runtime_library};

#[test]
fn a_non_library_is_an_error_and_the_right_one_loads_after() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let model = fixtures.join("planner_valid.onnx");
    let not_a_library = fixtures.join("corrupt.onnx");
    match Policy::load(&model, Some(&not_a_library)) {
        Err(e @ PolicyError::RuntimeLibrary { .. }) => {
            assert!(e.to_string().contains("corrupt.onnx"), "{e}");
        }
        other => panic!("want RuntimeLibrary, got {other:?}"),
    }
    assert_eq!(loaded_runtime_library(), None);
    let p = Policy::load(&model, None).expect("the resolved library loads");
    assert_eq!(
        loaded_runtime_library().as_deref(),
        Some(p.runtime_library())
    );
}
