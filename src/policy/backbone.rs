//! The two learned backbones behind one interface: the PCT-style graph-attention network
//! ([`Net`]) and GOPT's packing transformer ([`GoptNet`]). Training is written once, over the
//! [`Backbone`] trait; a model holds either as a [`Network`].

use serde::{Deserialize, Serialize};

use super::blocks::{NamedTensors, softmax};
use super::features;
use super::gopt::{self, GoptConfig, GoptInput, GoptNet};
use super::net::{Head, Net, NetConfig, NetInput};
use crate::packing::{Bin, Placement};
use crate::parcel::Parcel;

/// Which backbone: the name a model file, `train --backbone` and the planners use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BackboneKind {
    /// The PCT-style graph-attention network (Zhao et al., ICLR 2022).
    #[default]
    Pct,
    /// GOPT's packing transformer (Xiong et al., RA-L 2024).
    Gopt,
}

impl BackboneKind {
    pub const ALL: [BackboneKind; 2] = [BackboneKind::Pct, BackboneKind::Gopt];

    pub fn name(self) -> &'static str {
        match self {
            BackboneKind::Pct => "pct",
            BackboneKind::Gopt => "gopt",
        }
    }
}

impl std::fmt::Display for BackboneKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BackboneKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown backbone `{s}`; expected pct or gopt"))
    }
}

/// What training needs of a network: its parameters, its inputs, and both heads forward and
/// backward. Backward passes add into `grad`.
pub trait Backbone: Clone + Send + Sync {
    type Input: Clone + Send + Sync;
    type Cache;

    fn params(&self) -> &[f32];
    fn params_mut(&mut self) -> &mut [f32];
    /// Queued parcels the policy sees besides the current one.
    fn extra_items(&self) -> usize;
    fn policy_input(&self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> Self::Input;
    fn value_input(&self, bin: &Bin) -> Self::Input;
    /// Logits over the candidates of `inp`, and the cache for backward.
    fn policy_forward(&self, inp: &Self::Input) -> (Vec<f32>, Self::Cache);
    fn value_forward(&self, inp: &Self::Input) -> (f32, Self::Cache);
    fn policy_backward(
        &self,
        inp: &Self::Input,
        c: &Self::Cache,
        dlogits: &[f32],
        grad: &mut [f32],
    );
    fn value_backward(&self, inp: &Self::Input, c: &Self::Cache, dvalue: f32, grad: &mut [f32]);
    /// Inference on many inputs at once, each for the policy (`true`: logits) or the critic
    /// (`false`: the value); returns (logits, value) per input.
    fn infer(&self, inputs: &[(&Self::Input, bool)]) -> Vec<(Vec<f32>, f32)>;
    /// The parameters of the critic's own head (the layers after the pooled embedding): all a
    /// critic refit trains, so the policy's numbers stay bit for bit the same.
    fn critic_head(&self) -> Vec<std::ops::Range<usize>>;
    /// Whether `other` builds the same [`Backbone::value_input`] of a bin as `self` (the part of
    /// the configuration the features read), so that one input serves both.
    fn same_value_input(&self, other: &Self) -> bool;
}

impl Backbone for Net {
    type Input = NetInput;
    type Cache = super::net::Cache;

    fn params(&self) -> &[f32] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }
    fn extra_items(&self) -> usize {
        self.cfg.extra_items
    }
    fn policy_input(&self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> NetInput {
        features::pct::policy_input(bin, cands, queue, self.cfg.sight())
    }
    fn value_input(&self, bin: &Bin) -> NetInput {
        features::pct::value_input(bin, self.cfg.sight())
    }
    fn policy_forward(&self, inp: &NetInput) -> (Vec<f32>, Self::Cache) {
        let c = self.forward(inp, Head::Policy);
        (c.logits.clone(), c)
    }
    fn value_forward(&self, inp: &NetInput) -> (f32, Self::Cache) {
        let c = self.forward(inp, Head::Value);
        (c.value, c)
    }
    fn policy_backward(&self, inp: &NetInput, c: &Self::Cache, dlogits: &[f32], grad: &mut [f32]) {
        self.backward(inp, c, Head::Policy, dlogits, 0.0, grad);
    }
    fn value_backward(&self, inp: &NetInput, c: &Self::Cache, dvalue: f32, grad: &mut [f32]) {
        self.backward(inp, c, Head::Value, &[], dvalue, grad);
    }
    fn infer(&self, inputs: &[(&NetInput, bool)]) -> Vec<(Vec<f32>, f32)> {
        let heads: Vec<(&NetInput, Head)> = inputs
            .iter()
            .map(|&(i, p)| (i, if p { Head::Policy } else { Head::Value }))
            .collect();
        Net::infer(self, &heads)
    }
    fn critic_head(&self) -> Vec<std::ops::Range<usize>> {
        self.shapes().ranges("critic.")
    }
    fn same_value_input(&self, other: &Self) -> bool {
        self.cfg.sight() == other.cfg.sight()
    }
}

impl Backbone for GoptNet {
    type Input = GoptInput;
    type Cache = gopt::GoptCache;

    fn params(&self) -> &[f32] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }
    fn extra_items(&self) -> usize {
        0
    }
    fn policy_input(&self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> GoptInput {
        features::gopt::policy_input(bin, cands, &queue[0])
    }
    fn value_input(&self, bin: &Bin) -> GoptInput {
        features::gopt::value_input(bin, self.cfg.max_ems)
    }
    fn policy_forward(&self, inp: &GoptInput) -> (Vec<f32>, Self::Cache) {
        let c = GoptNet::policy_forward(self, inp);
        (c.logits.clone(), c)
    }
    fn value_forward(&self, inp: &GoptInput) -> (f32, Self::Cache) {
        let c = GoptNet::value_forward(self, inp);
        (c.value, c)
    }
    fn policy_backward(&self, inp: &GoptInput, c: &Self::Cache, dlogits: &[f32], grad: &mut [f32]) {
        GoptNet::policy_backward(self, inp, c, dlogits, grad);
    }
    fn value_backward(&self, inp: &GoptInput, c: &Self::Cache, dvalue: f32, grad: &mut [f32]) {
        GoptNet::value_backward(self, inp, c, dvalue, grad);
    }
    fn infer(&self, inputs: &[(&GoptInput, bool)]) -> Vec<(Vec<f32>, f32)> {
        GoptNet::infer(self, inputs)
    }
    fn critic_head(&self) -> Vec<std::ops::Range<usize>> {
        self.shapes().ranges("critic.")
    }
    fn same_value_input(&self, other: &Self) -> bool {
        self.cfg.max_ems == other.cfg.max_ems
    }
}

/// A network's configuration, as the model file stores it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NetworkConfig {
    Pct(NetConfig),
    Gopt(GoptConfig),
}

impl NetworkConfig {
    pub fn kind(&self) -> BackboneKind {
        match self {
            NetworkConfig::Pct(_) => BackboneKind::Pct,
            NetworkConfig::Gopt(_) => BackboneKind::Gopt,
        }
    }
}

/// Either backbone, with its weights.
#[derive(Clone, Debug, PartialEq)]
pub enum Network {
    Pct(Net),
    Gopt(GoptNet),
}

impl From<Net> for Network {
    fn from(n: Net) -> Self {
        Network::Pct(n)
    }
}

impl From<GoptNet> for Network {
    fn from(n: GoptNet) -> Self {
        Network::Gopt(n)
    }
}

impl Network {
    /// Fresh weights for `cfg`.
    pub fn new(cfg: NetworkConfig, seed: u64) -> Self {
        match cfg {
            NetworkConfig::Pct(c) => Net::new(c, seed).into(),
            NetworkConfig::Gopt(c) => GoptNet::new(c, seed).into(),
        }
    }

    pub fn kind(&self) -> BackboneKind {
        self.config().kind()
    }

    pub fn config(&self) -> NetworkConfig {
        match self {
            Network::Pct(n) => NetworkConfig::Pct(n.cfg),
            Network::Gopt(n) => NetworkConfig::Gopt(n.cfg),
        }
    }

    pub fn params(&self) -> &[f32] {
        match self {
            Network::Pct(n) => &n.params,
            Network::Gopt(n) => &n.params,
        }
    }

    pub fn params_mut(&mut self) -> &mut [f32] {
        match self {
            Network::Pct(n) => &mut n.params,
            Network::Gopt(n) => &mut n.params,
        }
    }

    /// Queued parcels the policy sees besides the current one.
    pub fn extra_items(&self) -> usize {
        match self {
            Network::Pct(n) => n.cfg.extra_items,
            Network::Gopt(_) => 0,
        }
    }

    pub fn named(&self) -> NamedTensors {
        match self {
            Network::Pct(n) => n.named(),
            Network::Gopt(n) => n.named(),
        }
    }

    /// P(a|s) over `cands` for `queue[0]`.
    pub fn policy(&self, bin: &Bin, cands: &[Placement], queue: &[Parcel]) -> Vec<f32> {
        if cands.is_empty() {
            return Vec::new();
        }
        let logits = match self {
            Network::Pct(n) => Backbone::policy_forward(n, &n.policy_input(bin, cands, queue)).0,
            Network::Gopt(n) => Backbone::policy_forward(n, &n.policy_input(bin, cands, queue)).0,
        };
        softmax(&logits)
    }

    /// V(B): the utilization the critic expects still to be gained in this bin.
    pub fn value(&self, bin: &Bin) -> f32 {
        match self {
            Network::Pct(n) => Backbone::value_forward(n, &n.value_input(bin)).0,
            Network::Gopt(n) => Backbone::value_forward(n, &n.value_input(bin)).0,
        }
    }
}

/// One state the search asks the network about: the bin, the candidates of the queue's first
/// parcel (empty when only the value is wanted) and the queue.
#[derive(Clone, Copy, Debug)]
pub struct StateQuery<'a> {
    pub bin: &'a Bin,
    pub cands: &'a [Placement],
    pub queue: &'a [Parcel],
    /// Whether V(s) is wanted too (a value pass costs about as much as a policy pass; a search
    /// that only follows the policy skips it). Without it, [`StateEval::value`] is NaN.
    pub value: bool,
}

/// The network's answer: P(a|s) over the candidates (empty without candidates) and V(s).
#[derive(Clone, Debug, PartialEq)]
pub struct StateEval {
    pub policy: Vec<f32>,
    pub value: f32,
}

impl Network {
    /// P(a|s) and V(s) of many states at once, in one batched pass ([`Net::infer`],
    /// [`GoptNet::infer`]). The same numbers as [`Network::policy`] and [`Network::value`], up to
    /// f32 rounding.
    pub fn evaluate(&self, states: &[StateQuery]) -> Vec<StateEval> {
        match self {
            Network::Pct(n) => evaluate_batch(n, states),
            Network::Gopt(n) => evaluate_batch(n, states),
        }
    }
}

impl Network {
    /// V(B) of every bin in `bins` by each of `critics`, as `[critic][bin]`: the same numbers as
    /// [`Network::evaluate`] with value-only queries, one critic at a time. A bin's value input is
    /// built once for all the critics that read the same features of it (an ensemble of critics
    /// of one configuration shares every input), not once per critic.
    pub fn critic_values(critics: &[&Network], bins: &[&Bin]) -> Vec<Vec<f32>> {
        let mut out: Vec<Vec<f32>> = vec![Vec::new(); critics.len()];
        let mut done = vec![false; critics.len()];
        for i in 0..critics.len() {
            if done[i] {
                continue;
            }
            // The critics from i on that share i's value input, i among them.
            let group: Vec<usize> = (i..critics.len())
                .filter(|&j| !done[j] && critics[i].same_value_input(critics[j]))
                .collect();
            let values = match critics[i] {
                Network::Pct(_) => values_batch(&backbones(critics, &group, Network::pct), bins),
                Network::Gopt(_) => values_batch(&backbones(critics, &group, Network::gopt), bins),
            };
            for (&j, v) in group.iter().zip(values) {
                done[j] = true;
                out[j] = v;
            }
        }
        out
    }

    fn same_value_input(&self, other: &Network) -> bool {
        match (self, other) {
            (Network::Pct(a), Network::Pct(b)) => a.same_value_input(b),
            (Network::Gopt(a), Network::Gopt(b)) => a.same_value_input(b),
            _ => false,
        }
    }

    fn pct(&self) -> Option<&Net> {
        match self {
            Network::Pct(n) => Some(n),
            Network::Gopt(_) => None,
        }
    }

    fn gopt(&self) -> Option<&GoptNet> {
        match self {
            Network::Gopt(n) => Some(n),
            Network::Pct(_) => None,
        }
    }
}

/// The backbones of `nets[group]`, all of one kind (`kind` picks it out of each).
fn backbones<'a, B>(
    nets: &[&'a Network],
    group: &[usize],
    kind: impl Fn(&'a Network) -> Option<&'a B>,
) -> Vec<&'a B> {
    group.iter().filter_map(|&j| kind(nets[j])).collect()
}

/// [`Network::critic_values`] for critics of one backbone that share their value inputs: the
/// inputs are built by the first, and every critic infers on them.
fn values_batch<B: Backbone>(nets: &[&B], bins: &[&Bin]) -> Vec<Vec<f32>> {
    let Some(first) = nets.first() else {
        return Vec::new();
    };
    let inputs: Vec<B::Input> = bins.iter().map(|b| first.value_input(b)).collect();
    let refs: Vec<(&B::Input, bool)> = inputs.iter().map(|i| (i, false)).collect();
    nets.iter()
        .map(|n| n.infer(&refs).into_iter().map(|o| o.1).collect())
        .collect()
}

/// [`Network::evaluate`] for one backbone: a value input per state and a policy input per state
/// with candidates, in one [`Backbone::infer`] call.
fn evaluate_batch<B: Backbone>(n: &B, states: &[StateQuery]) -> Vec<StateEval> {
    let inputs: Vec<(B::Input, bool)> = states
        .iter()
        .flat_map(|s| {
            let value = s.value.then(|| (n.value_input(s.bin), false));
            let policy =
                (!s.cands.is_empty()).then(|| (n.policy_input(s.bin, s.cands, s.queue), true));
            value.into_iter().chain(policy)
        })
        .collect();
    let refs: Vec<(&B::Input, bool)> = inputs.iter().map(|(i, p)| (i, *p)).collect();
    let mut out = n.infer(&refs).into_iter();
    states
        .iter()
        .map(|s| {
            let value = if s.value {
                out.next().map_or(0.0, |o| o.1)
            } else {
                f32::NAN
            };
            let policy = if s.cands.is_empty() {
                Vec::new()
            } else {
                softmax(&out.next().map(|o| o.0).unwrap_or_default())
            };
            StateEval { policy, value }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::packing::{BinSpec, PackConfig};
    use crate::parcel::Dims;

    #[test]
    fn critics_sharing_inputs_value_bins_as_each_alone() {
        let cfg = PackConfig::for_bin(BinSpec { l: 10, w: 8, h: 6 });
        let empty = Bin::new(cfg.bin);
        let mut two = Bin::new(cfg.bin);
        for (id, d) in [(0, Dims::new(4, 3, 2)), (1, Dims::new(3, 2, 2))] {
            let p = Parcel::new(id, d);
            let c = two.candidates(&p, &cfg);
            two.place(&p, &c.placements[0]);
        }
        let small = GoptConfig {
            d: 6,
            hidden: 5,
            layers: 2,
            max_ems: 8,
        };
        let narrow = NetConfig {
            max_boxes: 1,
            ..NetConfig::default()
        };
        // Two PCT critics that share inputs, a GOPT one, and a PCT one that sees fewer boxes.
        let critics: Vec<Network> = vec![
            Net::new(NetConfig::default(), 1).into(),
            GoptNet::new(small, 2).into(),
            Net::new(NetConfig::default(), 3).into(),
            Net::new(narrow, 4).into(),
        ];
        let refs: Vec<&Network> = critics.iter().collect();
        assert!(refs[0].same_value_input(refs[2]));
        assert!(!refs[0].same_value_input(refs[1]) && !refs[0].same_value_input(refs[3]));
        let bins = [&empty, &two, &two];
        let shared = Network::critic_values(&refs, &bins);
        assert_eq!(shared.len(), critics.len());
        for (c, values) in critics.iter().zip(&shared) {
            let alone: Vec<f32> = bins
                .iter()
                .map(|b| {
                    let q = StateQuery {
                        bin: b,
                        cands: &[],
                        queue: &[],
                        value: true,
                    };
                    c.evaluate(&[q])[0].value
                })
                .collect();
            assert_eq!(values, &alone);
        }
        // The narrow critic sees one box of two, so it reads the bins differently from the first.
        assert_ne!(shared[0], shared[3]);
        assert!(Network::critic_values(&[], &bins).is_empty());
    }
}
