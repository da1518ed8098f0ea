//! Long-term memory (`memory.d/`): flagged mistakes and the lessons drawn from them, retrieved
//! for a prompt by stage, skill and parameter and ranked by BM25 text similarity of the entry's
//! instruction, subtask and lesson to the current instruction and subtask.
//!
//! The index is built once: an inverted index from token to postings whose BM25 term weight is
//! precomputed, so a query only adds `idf × weight` per posting into a dense score array and keeps
//! the top k in a small heap. Entries that pass the filters but share no word with the query
//! still qualify, after every scored one, in file order. Ties are broken by file order, so
//! retrieval is deterministic.

use bumble_bundle::model::MemoryEntry;
use std::cmp::Ordering;
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::path::{Path, PathBuf};

/// BM25 term-frequency saturation.
const K1: f32 = 1.2;
/// BM25 length normalisation.
const B: f32 = 0.75;

/// Words too common to rank by.
const STOPWORDS: &[&str] = &[
    "a", "an", "and", "are", "as", "at", "be", "by", "for", "from", "in", "is", "it", "its", "of",
    "on", "or", "that", "the", "this", "to", "was", "were", "with",
];

/// Lower-cased alphanumeric words of `text`, stopwords removed.
pub fn tokenize(text: &str) -> impl Iterator<Item = String> + '_ {
    text.split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .filter(|w| !STOPWORDS.contains(&w.as_str()))
}

/// token → postings `(entry, BM25 term weight without idf)`.
type Postings = HashMap<String, Vec<(u32, f32)>>;

/// What entries are looked up for: the `stage` (and `skill`, `parameter` when given) they
/// must be of, and the current `instruction` and `subtask` they are ranked by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lookup<'a> {
    /// `skill_selection`, `parameter` or `lesson`.
    pub stage: &'a str,
    /// Only entries of this skill, when given.
    pub skill: Option<&'a str>,
    /// Only entries of this parameter, when given.
    pub parameter: Option<&'a str>,
    /// The user's instruction.
    pub instruction: &'a str,
    /// The current subtask.
    pub subtask: &'a str,
}

/// One retrieval result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit<'a> {
    /// The entry.
    pub entry: &'a MemoryEntry,
    /// Its BM25 score (0 for entries that passed the filters on no shared word).
    pub score: f32,
    /// Its position in the store (file order).
    pub index: usize,
    /// The folder its file lives in (its `image` is relative to it), when known.
    pub dir: Option<&'a Path>,
}

impl Hit<'_> {
    /// The entry's image path, when it has one and the folder is known.
    pub fn image_path(&self) -> Option<PathBuf> {
        Some(self.dir?.join(self.entry.image.as_ref()?))
    }
}

/// The long-term memory store with its index.
#[derive(Debug, Clone, Default)]
pub struct LongTermMemory {
    entries: Vec<MemoryEntry>,
    dirs: Vec<Option<PathBuf>>,
    /// (stage, skill) key → token → postings `(entry, BM25 term weight without idf)`: a query
    /// with a skill reads one group only.
    groups: BTreeMap<(u32, u32), Postings>,
    /// token → number of entries containing it (over the whole store, for idf).
    df: HashMap<String, u32>,
    /// Interned keys per entry: stage, skill, parameter (0 = none).
    keys: Vec<[u32; 3]>,
    names: BTreeMap<String, u32>,
    /// entries by stage key, in file order.
    by_stage: HashMap<u32, Vec<u32>>,
}

#[derive(PartialEq)]
struct Ranked(f32, u32);
impl Eq for Ranked {}
impl PartialOrd for Ranked {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ranked {
    /// "Greater" = better: higher score, then earlier entry.
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0).then(other.1.cmp(&self.1))
    }
}

impl LongTermMemory {
    /// The store of a loaded bundle's `memory.d/`, in the bundle's file order.
    pub fn from_bundle(bundle: &bumble_bundle::Bundle) -> Self {
        Self::build(
            bundle
                .memory
                .iter()
                .map(|(d, e)| (Some(d.clone()), e.clone()))
                .collect(),
        )
    }

    /// A store of entries without folders (tests, benches, synthetic memories).
    pub fn from_entries(entries: Vec<MemoryEntry>) -> Self {
        Self::build(entries.into_iter().map(|e| (None, e)).collect())
    }

    fn intern(names: &mut BTreeMap<String, u32>, s: &str) -> u32 {
        let next = names.len() as u32 + 1;
        *names.entry(s.to_string()).or_insert(next)
    }

    fn build(items: Vec<(Option<PathBuf>, MemoryEntry)>) -> Self {
        let mut m = LongTermMemory::default();
        let mut tfs: Vec<(u32, HashMap<String, u32>, u32)> = Vec::with_capacity(items.len());
        for (i, (dir, e)) in items.into_iter().enumerate() {
            let i = i as u32;
            let stage = Self::intern(&mut m.names, &e.stage);
            let skill = e
                .skill
                .as_deref()
                .map_or(0, |s| Self::intern(&mut m.names, s));
            let param = e
                .parameter
                .as_deref()
                .map_or(0, |s| Self::intern(&mut m.names, s));
            m.keys.push([stage, skill, param]);
            m.by_stage.entry(stage).or_default().push(i);
            let mut tf: HashMap<String, u32> = HashMap::new();
            let mut len = 0u32;
            let sub = e.subtask.as_deref().unwrap_or("");
            for t in tokenize(&e.instruction)
                .chain(tokenize(sub))
                .chain(tokenize(&e.lesson))
            {
                *tf.entry(t).or_insert(0) += 1;
                len += 1;
            }
            tfs.push((i, tf, len));
            m.entries.push(e);
            m.dirs.push(dir);
        }
        let n = tfs.len().max(1) as f32;
        let avg = (tfs.iter().map(|t| t.2 as f32).sum::<f32>() / n).max(1.0);
        for (i, tf, len) in tfs {
            let norm = K1 * (1.0 - B + B * len as f32 / avg);
            let mut terms: Vec<(String, u32)> = tf.into_iter().collect();
            terms.sort_unstable();
            let [stage, skill, _] = m.keys[i as usize];
            let group = m.groups.entry((stage, skill)).or_default();
            for (t, f) in terms {
                *m.df.entry(t.clone()).or_insert(0) += 1;
                let f = f as f32;
                group
                    .entry(t)
                    .or_default()
                    .push((i, f * (K1 + 1.0) / (f + norm)));
            }
        }
        m
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the store is empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// All entries, in file order.
    pub fn entries(&self) -> &[MemoryEntry] {
        &self.entries
    }

    /// The top `k` entries for `q`, best first.
    pub fn retrieve(&self, q: &Lookup<'_>, k: usize) -> Vec<&MemoryEntry> {
        self.retrieve_hits(q, k)
            .into_iter()
            .map(|h| h.entry)
            .collect()
    }

    /// [`retrieve`](Self::retrieve) with scores and folders.
    pub fn retrieve_hits(&self, q: &Lookup<'_>, k: usize) -> Vec<Hit<'_>> {
        let Lookup {
            stage,
            skill,
            parameter,
            instruction,
            subtask,
        } = *q;
        if k == 0 {
            return Vec::new();
        }
        let Some(&stage_key) = self.names.get(stage) else {
            return Vec::new();
        };
        let want = |name: Option<&str>| -> Option<Option<u32>> {
            match name {
                None => Some(None),
                Some(n) => self.names.get(n).map(|k| Some(*k)),
            }
        };
        // a skill or parameter no entry has: nothing can match
        let (Some(skill_key), Some(param_key)) = (want(skill), want(parameter)) else {
            return Vec::new();
        };
        let passes = |i: u32| {
            let [s, sk, p] = self.keys[i as usize];
            s == stage_key && skill_key.is_none_or(|k| k == sk) && param_key.is_none_or(|k| k == p)
        };
        let n = self.entries.len() as f32;
        let mut query: Vec<String> = tokenize(instruction).chain(tokenize(subtask)).collect();
        query.sort_unstable();
        query.dedup();
        let idf: Vec<(&str, f32)> = query
            .iter()
            .filter_map(|t| {
                let df = *self.df.get(t)? as f32;
                Some((t.as_str(), (1.0 + (n - df + 0.5) / (df + 0.5)).ln()))
            })
            .collect();
        let groups: Vec<&Postings> = match skill_key {
            Some(sk) => self.groups.get(&(stage_key, sk)).into_iter().collect(),
            None => self
                .groups
                .range((stage_key, 0)..=(stage_key, u32::MAX))
                .map(|(_, g)| g)
                .collect(),
        };
        // dense scores: BM25 weights are > 0, so 0 marks an entry no query word touched
        let mut scores = vec![0f32; self.entries.len()];
        let mut touched: Vec<u32> = Vec::new();
        for group in groups {
            for &(t, idf) in &idf {
                let Some(post) = group.get(t) else { continue };
                for &(i, w) in post {
                    if param_key.is_some() && !passes(i) {
                        continue;
                    }
                    let s = &mut scores[i as usize];
                    if *s == 0.0 {
                        touched.push(i);
                    }
                    *s += idf * w;
                }
            }
        }
        let mut heap: BinaryHeap<std::cmp::Reverse<Ranked>> = BinaryHeap::with_capacity(k + 1);
        for &i in &touched {
            let r = Ranked(scores[i as usize], i);
            if heap.len() < k {
                heap.push(std::cmp::Reverse(r));
            } else if heap.peek().is_some_and(|worst| r > worst.0) {
                heap.pop();
                heap.push(std::cmp::Reverse(r));
            }
        }
        let mut ranked: Vec<Ranked> = heap.into_iter().map(|r| r.0).collect();
        ranked.sort_by(|a, b| b.cmp(a));
        if ranked.len() < k
            && let Some(all) = self.by_stage.get(&stage_key)
        {
            for &i in all {
                if ranked.len() >= k {
                    break;
                }
                if passes(i) && scores[i as usize] == 0.0 {
                    ranked.push(Ranked(0.0, i));
                }
            }
        }
        ranked
            .into_iter()
            .map(|Ranked(score, i)| Hit {
                entry: &self.entries[i as usize],
                score,
                index: i as usize,
                dir: self.dirs[i as usize].as_deref(),
            })
            .collect()
    }
}
