#pragma once
// One writer per run folder: `meshgrad train --out RUN` holds an exclusive flock(2) on RUN/.lock for
// the life of the process. The kernel drops the lock when the process ends however it ends (SIGKILL
// included), so a killed run never leaves it stuck; the file itself stays and holds the last
// holder's PID, which a refused second writer quotes.
#include <string>

namespace mg::model {

class RunLock {
 public:
  // Creates RUN (and its parents) if needed and takes the lock, or throws mg::Error naming the
  // folder and the PID that holds it. Then removes the temporaries (NAME.tmp-<pid>) that killed
  // writers left in RUN and its stage folders.
  explicit RunLock(const std::string& run);
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;
  ~RunLock();

 private:
  int fd_ = -1;
};

}  // namespace mg::model
