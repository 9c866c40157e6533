//! Checkpoints in safetensors: every network and target, Adam's moments, optionally the replay
//! buffer, and (as JSON in the header's metadata) the step counters, the RNG state and what it
//! takes to rebuild the environments. Files are written beside their final name and renamed, so a
//! run killed while saving keeps its previous checkpoint. Every tensor's bytes and the rest of the
//! metadata carry a CRC-32C ([`CHECKSUMS`]), verified on reading: a flipped bit names its tensor.

use std::collections::HashMap;
use std::path::Path;

use burn::tensor::Device;
use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use crate::nets::{Ensemble, tensor_from, tensor_to_vec};
use crate::{NetworkInputs, ObservationNormalizer, ReplayBuffer, Td3, Td3Error};

/// Format tag in every checkpoint's metadata.
pub const FORMAT: &str = "mason-td3/1";

/// Metadata key of the checksums: a JSON map from each tensor's name, and from `__metadata__`
/// for the other metadata entries, to the CRC-32C of its bytes. Files written before it existed have
/// none and are read unchecked.
pub const CHECKSUMS: &str = "crc32c";
/// The key in [`CHECKSUMS`] that covers the metadata itself.
const METADATA_CHECKSUM: &str = "__metadata__";

/// CRC-32C of the metadata entries other than [`CHECKSUMS`], in key order.
fn metadata_crc(metadata: &HashMap<String, String>) -> u32 {
    let mut keys: Vec<&String> = metadata.keys().filter(|k| *k != CHECKSUMS).collect();
    keys.sort();
    keys.iter().fold(0, |crc, k| {
        let crc = crc32c::crc32c_append(crc, k.as_bytes());
        crc32c::crc32c_append(crc32c::crc32c_append(crc, &[0]), metadata[*k].as_bytes())
    })
}

/// Named f32 arrays with shapes, ready to write.
#[derive(Default)]
pub struct TensorSet {
    entries: Vec<(String, Vec<usize>, Vec<u8>)>,
}

impl TensorSet {
    /// Adds an array.
    pub fn push(&mut self, name: impl Into<String>, shape: Vec<usize>, values: &[f32]) {
        self.entries.push((name.into(), shape, values.iter().flat_map(|v| v.to_le_bytes()).collect()));
    }

    /// Adds every parameter of a network under `prefix.i`.
    pub fn push_network(&mut self, prefix: &str, net: &Ensemble) {
        for (i, (shape, values)) in net.to_vecs().into_iter().enumerate() {
            self.push(format!("{prefix}.{i}"), shape.to_vec(), &values);
        }
    }

    /// Writes the arrays and the metadata to `path` (atomically, by rename).
    pub fn write(self, path: &Path, mut metadata: HashMap<String, String>) -> Result<(), Td3Error> {
        let mut checksums: std::collections::BTreeMap<&str, u32> =
            self.entries.iter().map(|(name, _, bytes)| (name.as_str(), crc32c::crc32c(bytes))).collect();
        checksums.insert(METADATA_CHECKSUM, metadata_crc(&metadata));
        metadata.insert(CHECKSUMS.into(), serde_json::to_string(&checksums).expect("plain data"));
        let views: Vec<(String, TensorView<'_>)> = self
            .entries
            .iter()
            .map(|(name, shape, bytes)| {
                TensorView::new(Dtype::F32, shape.clone(), bytes)
                    .map(|v| (name.clone(), v))
                    .map_err(|e| Td3Error::Checkpoint { path: path.to_owned(), what: format!("tensor `{name}`: {e}") })
            })
            .collect::<Result<_, _>>()?;
        let partial = path.with_extension("safetensors.partial");
        let io = |what: String| Td3Error::Checkpoint { path: path.to_owned(), what };
        safetensors::serialize_to_file(views, Some(metadata), &partial).map_err(|e| io(e.to_string()))?;
        std::fs::rename(&partial, path).map_err(|e| io(e.to_string()))
    }
}

/// A checkpoint file read into memory.
pub struct Loaded {
    bytes: Vec<u8>,
    path: std::path::PathBuf,
}

impl Loaded {
    /// Reads a checkpoint.
    pub fn read(path: &Path) -> Result<Self, Td3Error> {
        let bytes = std::fs::read(path)
            .map_err(|e| Td3Error::Checkpoint { path: path.to_owned(), what: format!("cannot read it: {e}") })?;
        Self::from_bytes(bytes, path)
    }

    /// A checkpoint's bytes, read from `path` (which errors name), checked as [`Self::read`] does.
    pub fn from_bytes(bytes: Vec<u8>, path: &Path) -> Result<Self, Td3Error> {
        let loaded = Self { bytes, path: path.to_owned() };
        let meta = loaded.metadata()?;
        let format = meta.get("format").cloned();
        if format.as_deref() != Some(FORMAT) {
            return Err(loaded.error(format!("format {format:?}: expected \"{FORMAT}\"")));
        }
        loaded.verify(&meta)?;
        Ok(loaded)
    }

    /// Checks every checksum in [`CHECKSUMS`] and that no tensor lacks one. A file without the
    /// map is refused too: Mason always writes it, so its absence means the header was edited (and
    /// skipping the check would let any flipped byte through).
    fn verify(&self, meta: &HashMap<String, String>) -> Result<(), Td3Error> {
        let Some(text) = meta.get(CHECKSUMS) else {
            return Err(self.error(format!(
                "the header has no `{CHECKSUMS}` checksums, which Mason writes in every file: edited or not Mason's"
            )));
        };
        let sums: HashMap<String, u32> =
            serde_json::from_str(text).map_err(|e| self.error(format!("metadata `{CHECKSUMS}`: {e}")))?;
        if sums.get(METADATA_CHECKSUM) != Some(&metadata_crc(meta)) {
            return Err(self.error("the header's metadata fails its checksum: the file is corrupt".into()));
        }
        let tensors = self.tensors()?;
        for (name, view) in tensors.tensors() {
            let crc = crc32c::crc32c(view.data());
            match sums.get(&name) {
                Some(&want) if want == crc => {}
                Some(want) => {
                    return Err(self.error(format!(
                        "tensor `{name}` fails its checksum (CRC-32C {crc:08x}, recorded {want:08x}): the file is corrupt"
                    )));
                }
                None => return Err(self.error(format!("tensor `{name}` has no checksum in `{CHECKSUMS}`"))),
            }
        }
        if let Some(missing) = sums.keys().find(|k| *k != METADATA_CHECKSUM && tensors.tensor(k).is_err()) {
            return Err(self.error(format!("tensor `{missing}` is listed in `{CHECKSUMS}` but missing")));
        }
        Ok(())
    }

    /// An error naming this file.
    pub fn error(&self, what: String) -> Td3Error {
        Td3Error::Checkpoint { path: self.path.clone(), what }
    }

    fn tensors(&self) -> Result<SafeTensors<'_>, Td3Error> {
        SafeTensors::deserialize(&self.bytes).map_err(|e| self.error(format!("not a safetensors file: {e}")))
    }

    /// The header's metadata.
    pub fn metadata(&self) -> Result<HashMap<String, String>, Td3Error> {
        let (_, meta) =
            SafeTensors::read_metadata(&self.bytes).map_err(|e| self.error(format!("not a safetensors file: {e}")))?;
        Ok(meta.metadata().clone().unwrap_or_default())
    }

    /// One array: its shape and values.
    pub fn array(&self, name: &str) -> Result<(Vec<usize>, Vec<f32>), Td3Error> {
        let tensors = self.tensors()?;
        let view = tensors.tensor(name).map_err(|_| self.error(format!("no tensor `{name}`")))?;
        if view.dtype() != Dtype::F32 {
            return Err(self.error(format!("tensor `{name}` is {:?}: expected F32", view.dtype())));
        }
        let values: Vec<f32> =
            view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        // Training never stores a non-finite number, so one here is damage, not data.
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(self.error(format!("tensor `{name}` holds {} at index {i}: the file is corrupt", values[i])));
        }
        Ok((view.shape().to_vec(), values))
    }

    /// Whether an array is present.
    pub fn has(&self, name: &str) -> bool {
        self.tensors().is_ok_and(|t| t.tensor(name).is_ok())
    }

    /// Loads `prefix.i` into a network of the same shape.
    pub fn network_into(&self, prefix: &str, net: &mut Ensemble, device: &Device) -> Result<(), Td3Error> {
        for i in 0..net.params.len() {
            let name = format!("{prefix}.{i}");
            let (shape, values) = self.array(&name)?;
            let want = net.params[i].dims();
            if shape != want {
                return Err(self.error(format!("tensor `{name}` has shape {shape:?}: expected {want:?}")));
            }
            net.params[i] = tensor_from(values, want, device);
        }
        Ok(())
    }
}

/// Adds an agent's networks, targets and optimiser state; returns the metadata it needs.
pub fn push_agent(set: &mut TensorSet, agent: &Td3) -> HashMap<String, String> {
    set.push_network("actor", &agent.actor);
    set.push_network("actor_target", &agent.actor_target);
    set.push_network("critic", &agent.critic);
    set.push_network("critic_target", &agent.critic_target);
    let mut meta = HashMap::new();
    for (name, adam) in [("actor_adam", &agent.actor_optimizer), ("critic_adam", &agent.critic_optimizer)] {
        let mut times = Vec::new();
        for (i, state) in adam.export().into_iter().enumerate() {
            match state {
                Some((time, m, v)) => {
                    let (shape, m) = tensor_to_vec(&m);
                    set.push(format!("{name}.{i}.m"), shape.to_vec(), &m);
                    set.push(format!("{name}.{i}.v"), shape.to_vec(), &tensor_to_vec(&v).1);
                    times.push(Some(time));
                }
                None => times.push(None),
            }
        }
        meta.insert(format!("{name}.times"), serde_json::to_string(&times).expect("plain data"));
    }
    meta.insert("n_updates".into(), agent.n_updates.to_string());
    meta.extend(policy_metadata(agent));
    meta
}

/// What a policy needs besides the actor's tensors: its layer widths, the offsets it takes
/// besides the observation (`relative_inputs`, JSON, when it takes any), its set encoder's input
/// (`set_inputs`, JSON, and `observation_dim`, when it has one) and, when it normalises them,
/// their statistics (`obs_norm`, JSON).
pub fn policy_metadata(agent: &Td3) -> HashMap<String, String> {
    let mut meta = HashMap::from([("sizes".into(), serde_json::to_string(&agent.actor.sizes).expect("plain data"))]);
    if !agent.inputs.relative.is_empty() {
        meta.insert("relative_inputs".into(), serde_json::to_string(&agent.inputs.relative).expect("plain data"));
    }
    if let Some(set) = &agent.inputs.set {
        meta.insert("set_inputs".into(), serde_json::to_string(set).expect("plain data"));
        meta.insert("observation_dim".into(), agent.inputs.observation_dim.to_string());
    }
    if let Some(n) = &agent.normalizer {
        meta.insert("obs_norm".into(), serde_json::to_string(n).expect("plain data"));
    }
    meta
}

/// What the networks of a checkpoint or policy file take, from its actor's input width and its
/// `relative_inputs`.
pub fn load_inputs(loaded: &Loaded, input_dim: usize) -> Result<NetworkInputs, Td3Error> {
    let relative = relative_inputs(loaded)?;
    if let Some(set) = set_inputs(loaded)? {
        let meta = loaded.metadata()?;
        let observation_dim: usize = meta
            .get("observation_dim")
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| loaded.error("metadata `observation_dim` missing or not a number".into()))?;
        let inputs = NetworkInputs { observation_dim, relative, set: Some(set) };
        inputs.validate().map_err(|e| loaded.error(format!("`set_inputs`: {e}")))?;
        let encoder = inputs.set.as_ref().map(crate::SetInputs::encoder).expect("set above");
        if inputs.dim().checked_sub(encoder.input_dim()).map(|rest| rest + encoder.output_dim()) != Some(input_dim) {
            return Err(
                loaded.error(format!("`set_inputs` do not fit an actor of {input_dim} inputs after its encoder"))
            );
        }
        return Ok(inputs);
    }
    let offsets = relative.iter().try_fold(0usize, |sum, r| sum.checked_add(r.len));
    let observation_dim = offsets.and_then(|n| input_dim.checked_sub(n)).ok_or_else(|| {
        loaded.error(format!("{} relative inputs for an actor of {input_dim} inputs", relative.len()))
    })?;
    let inputs = NetworkInputs { observation_dim, relative, set: None };
    inputs.validate().map_err(|e| loaded.error(format!("`relative_inputs`: {e}")))?;
    Ok(inputs)
}

fn set_inputs(loaded: &Loaded) -> Result<Option<crate::SetInputs>, Td3Error> {
    match loaded.metadata()?.get("set_inputs") {
        Some(text) => serde_json::from_str(text).map(Some).map_err(|e| loaded.error(format!("`set_inputs`: {e}"))),
        None => Ok(None),
    }
}

fn relative_inputs(loaded: &Loaded) -> Result<Vec<mason_gym::RelativePosition>, Td3Error> {
    match loaded.metadata()?.get("relative_inputs") {
        Some(text) => serde_json::from_str(text).map_err(|e| loaded.error(format!("`relative_inputs`: {e}"))),
        None => Ok(Vec::new()),
    }
}

/// The input statistics of a checkpoint or policy file, if it has them, checked against the
/// networks' input dimension.
pub fn load_normalizer(loaded: &Loaded, obs_dim: usize) -> Result<Option<ObservationNormalizer>, Td3Error> {
    let meta = loaded.metadata()?;
    let Some(text) = meta.get("obs_norm") else { return Ok(None) };
    let n: ObservationNormalizer = serde_json::from_str(text).map_err(|e| loaded.error(format!("`obs_norm`: {e}")))?;
    n.validate(obs_dim).map_err(|e| loaded.error(format!("`obs_norm`: {e}")))?;
    Ok(Some(n))
}

/// Restores what [`push_agent`] saved into an agent built with the same settings.
pub fn load_agent(loaded: &Loaded, agent: &mut Td3) -> Result<(), Td3Error> {
    let device = agent.device().clone();
    let relative = relative_inputs(loaded)?;
    if relative != agent.inputs.relative {
        return Err(loaded.error(format!(
            "the run's networks take the relative positions {relative:?}, the task now offers {:?}",
            agent.inputs.relative
        )));
    }
    let set = set_inputs(loaded)?;
    if set != agent.inputs.set {
        return Err(loaded.error(format!(
            "the run's networks read the set {set:?}, these settings and the task {:?}",
            agent.inputs.set
        )));
    }
    loaded.network_into("actor", &mut agent.actor, &device)?;
    loaded.network_into("actor_target", &mut agent.actor_target, &device)?;
    loaded.network_into("critic", &mut agent.critic, &device)?;
    loaded.network_into("critic_target", &mut agent.critic_target, &device)?;
    let meta = loaded.metadata()?;
    let field = |key: &str| meta.get(key).ok_or_else(|| loaded.error(format!("metadata has no `{key}`")));
    for name in ["actor_adam", "critic_adam"] {
        let times: Vec<Option<usize>> = serde_json::from_str(field(&format!("{name}.times"))?)
            .map_err(|e| loaded.error(format!("`{name}.times`: {e}")))?;
        let mut states = Vec::new();
        for (i, time) in times.into_iter().enumerate() {
            states.push(match time {
                Some(t) => {
                    let (shape, m) = loaded.array(&format!("{name}.{i}.m"))?;
                    let (_, v) = loaded.array(&format!("{name}.{i}.v"))?;
                    let shape: [usize; 3] =
                        shape.try_into().map_err(|_| loaded.error(format!("`{name}.{i}.m` is not rank 3")))?;
                    Some((t, tensor_from(m, shape, &device), tensor_from(v, shape, &device)))
                }
                None => None,
            });
        }
        let adam = if name == "actor_adam" { &mut agent.actor_optimizer } else { &mut agent.critic_optimizer };
        if states.len() != adam.states.len() {
            return Err(loaded.error(format!("`{name}` has {} states: expected {}", states.len(), adam.states.len())));
        }
        adam.import(states);
    }
    agent.n_updates = field("n_updates")?.parse().map_err(|e| loaded.error(format!("`n_updates`: {e}")))?;
    if agent.normalizer.is_some() {
        let dim = agent.inputs.dim();
        agent.normalizer = Some(
            load_normalizer(loaded, dim)?
                .ok_or_else(|| loaded.error("metadata has no `obs_norm`: the run normalises observations".into()))?,
        );
    }
    Ok(())
}

const BUFFER_ARRAYS: [&str; 5] =
    ["buffer.observations", "buffer.actions", "buffer.rewards", "buffer.next_observations", "buffer.dones"];
const LABEL_ARRAYS: [&str; 2] = ["buffer.expert_actions", "buffer.expert_mask"];

/// Adds the replay buffer's stored transitions; returns its metadata.
pub fn push_buffer(set: &mut TensorSet, buffer: &ReplayBuffer) -> HashMap<String, String> {
    let (arrays, position, full) = buffer.export();
    for (name, values) in BUFFER_ARRAYS.iter().zip(arrays) {
        set.push(*name, vec![values.len()], values);
    }
    for (name, values) in LABEL_ARRAYS.iter().zip(buffer.export_labels().into_iter().flatten()) {
        set.push(*name, vec![values.len()], values);
    }
    HashMap::from([("buffer.position".into(), position.to_string()), ("buffer.full".into(), full.to_string())])
}

/// Refills an empty buffer from a checkpoint, if it holds one (`Ok(false)` when not).
pub fn load_buffer(loaded: &Loaded, buffer: &mut ReplayBuffer) -> Result<bool, Td3Error> {
    if !loaded.has(BUFFER_ARRAYS[0]) {
        return Ok(false);
    }
    let meta = loaded.metadata()?;
    let position: usize = meta
        .get("buffer.position")
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| loaded.error("metadata `buffer.position` missing or not a number".into()))?;
    let full = meta.get("buffer.full").map(String::as_str) == Some("true");
    let arrays: Vec<Vec<f32>> = BUFFER_ARRAYS.iter().map(|n| loaded.array(n).map(|a| a.1)).collect::<Result<_, _>>()?;
    let views = [&arrays[0][..], &arrays[1][..], &arrays[2][..], &arrays[3][..], &arrays[4][..]];
    buffer.import(views, position, full).map_err(|e| loaded.error(format!("replay buffer: {e}")))?;
    if buffer.has_expert_labels() {
        let labels: Vec<Vec<f32>> =
            LABEL_ARRAYS.iter().map(|n| loaded.array(n).map(|a| a.1)).collect::<Result<_, _>>()?;
        buffer.import_labels([&labels[0], &labels[1]]).map_err(|e| loaded.error(format!("replay buffer: {e}")))?;
    }
    Ok(true)
}
