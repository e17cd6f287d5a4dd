#pragma once
// An output folder that appears complete or not at all: everything is written into
// FINAL.tmp-<pid>, and commit() renames it to FINAL. If the process fails part-way (an exception
// unwinds past the StagingDir), the temporary folder is removed and FINAL is untouched.
// An existing FINAL is replaced only if it holds `marker` (a file meshgrad itself writes, e.g.
// meta.json or manifest.json), so that a typo in --out never deletes a user's folder.
// What a killed earlier run left is cleaned up when the next StagingDir for FINAL is made: its
// FINAL.tmp-<pid> is removed, and a previous output it had moved aside (FINAL.old-<pid>) goes back
// to FINAL if FINAL is missing.
#include <string>

namespace mg::data {

class StagingDir {
 public:
  // Creates FINAL.tmp-<pid> (and FINAL's parent if needed). Throws mg::Error if FINAL exists
  // without marker, or the folder cannot be created.
  StagingDir(std::string final_dir, std::string marker);
  StagingDir(const StagingDir&) = delete;
  StagingDir& operator=(const StagingDir&) = delete;
  ~StagingDir();

  const std::string& path() const { return tmp_; }  // write here
  const std::string& final_path() const { return final_; }
  std::string file(const std::string& name) const { return tmp_ + "/" + name; }
  void commit();  // replaces FINAL (if it exists) with the staged folder

 private:
  std::string final_, marker_, tmp_;
  bool committed_ = false;
};

}  // namespace mg::data
