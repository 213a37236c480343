//! Fuzz target: a CTranslate2 model.bin must parse or fail with an error, never panic or
//! allocate beyond what the input can hold; every variable it holds converts to f32 and is
//! readable through `f32_tensor` with its own shape.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::speech::ct2::Ct2Model;

fuzz_target!(|data: &[u8]| {
    if let Ok(model) = Ct2Model::parse(data, Path::new("model.bin")) {
        for (name, v) in &model.variables {
            assert_eq!(v.to_f32().len(), v.len());
            let _ = model.f32_tensor(name, &v.shape);
            let _ = model.scalar(name);
        }
        for alias in model.aliases.keys() {
            let _ = model.get(alias);
        }
    }
});
