// Built against an installed meshgrad through find_package(meshgrad): proves the export works.
#include <cstdio>

#include "autograd/base/csr.hpp"
#include "autograd/base/error.hpp"

int main() {
  mg::Csr<float> a;
  a.rows = a.cols = 1;
  a.row_ptr = {0, 1};
  a.col = {0};
  a.val = {2.f};
  a.validate();
  std::printf("meshgrad consumer ok (nnz %lld)\n", (long long)a.nnz());
  return 0;
}
