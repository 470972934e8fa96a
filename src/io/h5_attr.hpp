// Scalar HDF5 attributes, shared by the trajectory and results files
// (internal to src/io).
#pragma once

#include <H5Cpp.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

namespace slipbench::h5 {

/// A scalar string attribute, fixed-length (NUL-padded), the only kind our
/// files write: it is stored inside the (checksummed) object header and read
/// with a plain copy of known size, while a variable-length string would be
/// read through the global heap, which has no checksum (results format 2's
/// promise, on which the bit-flip hardening relies).
inline void put_str_attr(H5::H5Object& o, const std::string& name, const std::string& v) {
  const H5::StrType t(H5::PredType::C_S1, std::max<std::size_t>(1, v.size()));
  t.setStrpad(H5T_STR_NULLPAD);
  o.createAttribute(name, t, H5::DataSpace(H5S_SCALAR)).write(t, v.data());
}

template <class T>
void put_num_attr(H5::H5Object& o, const std::string& name, const H5::PredType& t, T v) {
  H5::Attribute a = o.createAttribute(name, t, H5::DataSpace(H5S_SCALAR));
  a.write(t, &v);
}

/// What HDF5's error stack says of the failure `e` was thrown for, as h5py
/// words it: the outermost description and, in parentheses, the innermost
/// one ("unable to open group (incorrect metadata checksum after all read
/// attempts)"); the C++ exception names only the function ("H5Gopen2
/// failed"), which is all that is left if the stack is empty. Call it in the
/// handler, before any other HDF5 call clears the stack.
inline std::string error_text(const H5::Exception& e) {
  struct Ends {
    std::string outer, inner;
  } ends;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_DOWNWARD,
      [](unsigned, const H5E_error2_t* err, void* data) -> herr_t {
        auto* x = static_cast<Ends*>(data);
        if (err->desc && *err->desc) (x->outer.empty() ? x->outer : x->inner) = err->desc;
        return 0;
      },
      &ends);
  if (ends.outer.empty()) return e.getDetailMsg();
  return ends.inner.empty() ? ends.outer : ends.outer + " (" + ends.inner + ")";
}

inline bool& hdf5_close_failed_flag() {
  static bool flag = false;
  return flag;
}

/// Closes `f` once. libhdf5 1.10 crashes when a file whose H5Fclose failed
/// (a flush that hit a full disk) is closed again, which H5::H5File's
/// destructor would do; such a file object is therefore kept, reachable and
/// never destroyed, and the HDF5 exception is rethrown.
inline void close_once(std::unique_ptr<H5::H5File>& f) {
  if (!f) return;
  try {
    f->close();
    f.reset();
  } catch (const H5::Exception&) {
    static auto* abandoned = new std::vector<std::unique_ptr<H5::H5File>>;
    abandoned->push_back(std::move(f));
    hdf5_close_failed_flag() = true;
    throw;
  }
}

}  // namespace slipbench::h5
