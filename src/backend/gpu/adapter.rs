//! The adapters wgpu sees, what `swimnet info` shows of each, and the choice of one.

/// What `swimnet info` shows of an adapter.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub device_type: String,
    pub backend: String,
    pub driver: String,
    pub shader_f64: bool,
    pub hardware: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn is_hardware(t: wgpu::DeviceType) -> bool {
    matches!(
        t,
        wgpu::DeviceType::DiscreteGpu
            | wgpu::DeviceType::IntegratedGpu
            | wgpu::DeviceType::VirtualGpu
    )
}

fn summary(a: &wgpu::Adapter) -> AdapterSummary {
    let i = a.get_info();
    let l = a.limits();
    AdapterSummary {
        name: i.name.clone(),
        device_type: format!("{:?}", i.device_type),
        backend: format!("{:?}", i.backend),
        driver: format!("{} {}", i.driver, i.driver_info).trim().to_string(),
        shader_f64: a.features().contains(wgpu::Features::SHADER_F64),
        hardware: is_hardware(i.device_type),
        max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
        max_buffer_size: l.max_buffer_size,
        max_compute_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
    }
}

/// The adapters wgpu sees (compute-capable ones), best first: hardware before software.
pub fn adapters() -> Vec<(wgpu::Adapter, AdapterSummary)> {
    let inst = instance();
    let mut v: Vec<(wgpu::Adapter, AdapterSummary)> =
        pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()))
            .into_iter()
            .map(|a| {
                let s = summary(&a);
                (a, s)
            })
            .collect();
    v.sort_by_key(|(_, s)| {
        (
            !s.hardware,
            !matches!(s.device_type.as_str(), "DiscreteGpu"),
            !s.shader_f64,
        )
    });
    v
}

/// Which adapters a backend choice may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// A hardware GPU only (`auto`: never a software adapter for speed).
    Hardware,
    /// The best adapter there is, software included (`gpu`).
    Any,
}

/// The adapter a choice would take.
pub fn choose(choice: Choice) -> Option<(wgpu::Adapter, AdapterSummary)> {
    adapters()
        .into_iter()
        .find(|(_, s)| choice == Choice::Any || s.hardware)
}
