#include "models/data/dataset_coma.hpp"

#include <algorithm>
#include <filesystem>

#include "autograd/base/error.hpp"
#include "models/data/dataset_read.hpp"

namespace fs = std::filesystem;

namespace mg::data {

namespace {

std::vector<std::string> sorted_entries(const fs::path& dir, bool want_dirs, const std::string& ext) {
  std::vector<std::string> out;
  for (auto& e : fs::directory_iterator(dir)) {
    std::string name = e.path().filename().string();
    if (!name.empty() && name[0] == '.') continue;
    if (want_dirs ? e.is_directory() : (e.is_regular_file() && e.path().extension() == ext)) out.push_back(name);
  }
  std::sort(out.begin(), out.end(), natural_less);
  return out;
}

}  // namespace

FaceDataset read_coma(const std::string& root, const ComaOptions& coma, const DatasetOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(root, ec))
    throw Error(msg(root, ": not a folder (expected the coma layout ROOT/subject/sequence/frame.ply)"));
  if (coma.frame_step < 1) throw UsageError(msg("coma: frame step must be >= 1, got ", coma.frame_step));
  FaceDataset d;
  d.layout = "coma";
  d.root = root;
  d.identities = sorted_entries(root, true, "");
  if (d.identities.empty()) throw Error(msg(root, ": no subject folders (expected ROOT/subject/sequence/frame.ply)"));
  for (auto& [subject, _] : coma.neutral)
    if (std::find(d.identities.begin(), d.identities.end(), subject) == d.identities.end())
      throw UsageError(msg(root, ": neutral frame given for unknown subject '", printable(subject), "'"));

  struct Entry {
    int identity;
    std::string sequence, file;
    bool neutral;
  };
  std::vector<Entry> entries;
  std::vector<std::string> labels;
  std::vector<std::vector<std::string>> subject_sequences;  // [s]: its sequence folders, natural order
  for (int s = 0; s < int(d.identities.size()); ++s) {
    const std::string& subject = d.identities[size_t(s)];
    auto sequences = sorted_entries(fs::path(root) / subject, true, "");
    if (sequences.empty()) throw Error(msg(root, "/", subject, ": no sequence folders"));
    subject_sequences.push_back(sequences);
    std::string neutral;  // "sequence/frame.ply"
    auto it = coma.neutral.find(subject);
    if (it != coma.neutral.end()) {
      neutral = it->second;
      if (neutral.size() < 4 || neutral.substr(neutral.size() - 4) != ".ply") neutral += ".ply";
      if (!fs::is_regular_file(fs::path(root) / subject / neutral, ec))
        throw UsageError(msg(root, "/", subject, "/", neutral, ": the neutral frame chosen for subject '", subject,
                             "' does not exist"));
    }
    auto held_out = [&](const std::string& seq) {
      return std::find(coma.test_sequences.begin(), coma.test_sequences.end(), seq) != coma.test_sequences.end();
    };
    if (!neutral.empty() && held_out(neutral.substr(0, neutral.find('/'))))
      throw UsageError(msg(root, "/", subject, "/", neutral, ": the neutral frame chosen for subject '", subject,
                           "' is in a test sequence (the identity mesh must be a training mesh)"));
    bool found_neutral = false;
    for (auto& seq : sequences) {
      auto frames = sorted_entries(fs::path(root) / subject / seq, false, ".ply");
      if (frames.empty()) throw Error(msg(root, "/", subject, "/", seq, ": no .ply frames"));
      if (neutral.empty() && !held_out(seq)) neutral = seq + "/" + frames[0];
      labels.push_back(seq);
      for (size_t f = 0; f < frames.size(); ++f) {
        std::string rel = seq + "/" + frames[f];
        bool is_neutral = rel == neutral;
        if (!is_neutral && f % size_t(coma.frame_step) != 0) continue;
        found_neutral |= is_neutral;
        entries.push_back({s, seq, subject + "/" + rel, is_neutral});
      }
    }
    if (neutral.empty())
      throw UsageError(msg(root, "/", subject, ": every sequence is a test sequence (--test-expressions); at least one must train"));
    if (!found_neutral)
      throw Error(msg(root, "/", subject, "/", neutral, ": neutral frame not found among the frames"));
  }
  std::sort(labels.begin(), labels.end(), natural_less);
  labels.erase(std::unique(labels.begin(), labels.end()), labels.end());
  // Every subject performs every sequence (COMA: 12 × 12). A subject without one would silently
  // have no meshes of that expression; name the first folder that is missing instead.
  for (size_t s = 0; s < subject_sequences.size(); ++s)
    for (auto& seq : labels)
      if (!std::binary_search(subject_sequences[s].begin(), subject_sequences[s].end(), seq, natural_less)) {
        size_t other = 0;
        while (!std::binary_search(subject_sequences[other].begin(), subject_sequences[other].end(), seq, natural_less))
          ++other;
        throw Error(msg(root, "/", d.identities[s], "/", seq, ": missing sequence (", d.identities[other],
                        " has it; every subject needs every sequence)"));
      }
  for (auto& seq : coma.test_sequences)
    if (!std::binary_search(labels.begin(), labels.end(), seq, natural_less))
      throw UsageError(msg(root, ": --test-expressions names '", printable(seq), "', not a sequence of the data (",
                           labels.size(), " sequences: ", labels.front(), " .. ", labels.back(), ")"));
  if (coma.test_sequences.size() >= labels.size())
    throw UsageError(msg(root, ": --test-expressions holds out all ", labels.size(), " sequences; at least one must train"));
  d.expressions = labels;
  d.identity_mesh.assign(d.identities.size(), -1);
  for (auto& e : entries) {
    int label = int(std::lower_bound(labels.begin(), labels.end(), e.sequence, natural_less) - labels.begin());
    if (e.neutral) d.identity_mesh[size_t(e.identity)] = int(d.items.size());
    d.items.push_back({e.identity, label, e.file});
  }
  read_dataset_meshes(d, options);
  return d;
}

}  // namespace mg::data
