// Scalar HDF5 attributes, shared by the trajectory and results files
// (internal to src/io).
#pragma once

#include <H5Cpp.h>

#include <string>

namespace slipbench::h5 {

inline void put_str_attr(H5::H5Object& o, const std::string& name, const std::string& v) {
  const H5::StrType str(H5::PredType::C_S1, H5T_VARIABLE);
  H5::Attribute a = o.createAttribute(name, str, H5::DataSpace(H5S_SCALAR));
  a.write(str, v);
}

template <class T>
void put_num_attr(H5::H5Object& o, const std::string& name, const H5::PredType& t, T v) {
  H5::Attribute a = o.createAttribute(name, t, H5::DataSpace(H5S_SCALAR));
  a.write(t, &v);
}

}  // namespace slipbench::h5
