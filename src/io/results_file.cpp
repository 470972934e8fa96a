#include "slipbench/io/results_file.hpp"

#include <H5Cpp.h>
#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <filesystem>

#include "h5_attr.hpp"

namespace slipbench {

namespace {

constexpr int kFormatVersion = 1;
constexpr hsize_t kChunkRows = 256;

H5::CompType compound(const RowSchema& s) {
  H5::CompType ct(s.row_size());
  for (const RowField& f : s.fields()) {
    switch (f.kind) {
      case RowField::Kind::kF64:
        ct.insertMember(f.name, f.offset, H5::PredType::NATIVE_DOUBLE);
        break;
      case RowField::Kind::kI64:
        ct.insertMember(f.name, f.offset, H5::PredType::NATIVE_INT64);
        break;
      case RowField::Kind::kI8:
        ct.insertMember(f.name, f.offset, H5::PredType::NATIVE_INT8);
        break;
      case RowField::Kind::kStr: {
        H5::StrType st(H5::PredType::C_S1, f.size);
        st.setStrpad(H5T_STR_NULLPAD);
        ct.insertMember(f.name, f.offset, st);
        break;
      }
    }
  }
  return ct;
}

using h5::put_num_attr;
using h5::put_str_attr;

std::string get_str_attr(const H5::H5Object& o, const std::string& name) {
  H5::Attribute a = o.openAttribute(name);
  std::string v;
  a.read(a.getStrType(), v);
  return v;
}
template <class T>
T get_num_attr(const H5::H5Object& o, const std::string& name, const H5::PredType& t) {
  T v{};
  o.openAttribute(name).read(t, &v);
  return v;
}

}  // namespace

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

// HDF5's C++ objects are held by pointer: their copy assignment is
// deprecated (-Wdeprecated-copy).
struct ResultsWriter::Impl {
  std::string path, tmp;
  RowSchema schema;
  std::unique_ptr<H5::H5File> file;
  std::unique_ptr<H5::DataSet> runs;
  std::unique_ptr<H5::CompType> type;
  hsize_t n = 0;
  bool committed = false;
};

ResultsWriter::ResultsWriter(const std::string& path, const ResultsMeta& meta,
                             const RowSchema& schema)
    : impl_(std::make_unique<Impl>()) {
  check_writable(path);
  impl_->path = path;
  impl_->tmp = path + ".tmp." + std::to_string(getpid());
  impl_->schema = schema;
  H5::Exception::dontPrint();
  try {
    impl_->file = std::make_unique<H5::H5File>(impl_->tmp, H5F_ACC_TRUNC);
    H5::H5File& f = *impl_->file;
    put_str_attr(f, "format", "slipbench-results");
    put_num_attr<int>(f, "format_version", H5::PredType::NATIVE_INT, kFormatVersion);
    put_str_attr(f, "slipbench_version", meta.version.empty() ? SLIPBENCH_VERSION : meta.version);
    put_str_attr(f, "created", meta.created.empty() ? utc_now() : meta.created);
    put_num_attr<std::uint64_t>(f, "seed", H5::PredType::NATIVE_UINT64, meta.seed);
    put_num_attr<std::int64_t>(f, "runs_planned", H5::PredType::NATIVE_INT64, meta.runs_planned);
    put_str_attr(f, "shard", meta.shard);
    put_num_attr<int>(f, "complete", H5::PredType::NATIVE_INT, meta.complete ? 1 : 0);
    const H5::StrType str(H5::PredType::C_S1, H5T_VARIABLE);
    H5::DataSet s = f.createDataSet("study", str, H5::DataSpace(H5S_SCALAR));
    s.write(meta.study_text, str);
    impl_->type = std::make_unique<H5::CompType>(compound(schema));
    const hsize_t dims = 0, maxdims = H5S_UNLIMITED;
    H5::DataSpace sp(1, &dims, &maxdims);
    H5::DSetCreatPropList pl;
    pl.setChunk(1, &kChunkRows);
    pl.setDeflate(4);
    impl_->runs = std::make_unique<H5::DataSet>(f.createDataSet("runs", *impl_->type, sp, pl));
  } catch (const H5::Exception& e) {
    std::remove(impl_->tmp.c_str());
    throw IoError(path + ": cannot create results file: " + e.getDetailMsg());
  }
}

ResultsWriter::~ResultsWriter() {
  if (!impl_->committed) {
    try {
      impl_->runs.reset();
      if (impl_->file) impl_->file->close();
    } catch (...) {
    }
    std::remove(impl_->tmp.c_str());
  }
}

void ResultsWriter::append(const unsigned char* rows, std::size_t n) {
  if (n == 0) return;
  try {
    const hsize_t newsize = impl_->n + n;
    impl_->runs->extend(&newsize);
    H5::DataSpace fs = impl_->runs->getSpace();
    const hsize_t start = impl_->n, count = n;
    fs.selectHyperslab(H5S_SELECT_SET, &count, &start);
    H5::DataSpace ms(1, &count);
    impl_->runs->write(rows, *impl_->type, ms, fs);
    impl_->n = newsize;
  } catch (const H5::Exception& e) {
    throw IoError(impl_->path + ": write failed (disk full?): " + e.getDetailMsg());
  }
}

void ResultsWriter::add_trajectory(long index, const Trajectory& traj, const RunFields& fields) {
  try {
    if (!impl_->file->nameExists("trajectories")) impl_->file->createGroup("trajectories");
    H5::Group g = impl_->file->createGroup("trajectories/run_" + std::to_string(index));
    write_trajectory_group(g, traj, fields);
  } catch (const H5::Exception& e) {
    throw IoError(impl_->path + ": write failed: " + e.getDetailMsg());
  }
}

void ResultsWriter::commit() {
  try {
    impl_->runs->close();
    impl_->file->close();
  } catch (const H5::Exception& e) {
    throw IoError(impl_->path + ": close failed (disk full?): " + e.getDetailMsg());
  }
  if (std::rename(impl_->tmp.c_str(), impl_->path.c_str()) != 0)
    throw IoError(impl_->path + ": cannot rename temporary file into place");
  impl_->committed = true;
}

struct ResultsReader::Impl {
  std::string path;
  ResultsMeta meta;
  RowSchema schema;
  std::unique_ptr<H5::H5File> file;
  std::unique_ptr<H5::DataSet> runs;
  std::unique_ptr<H5::CompType> type;
  long n = 0;
};

ResultsReader::ResultsReader(const std::string& path) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  H5::Exception::dontPrint();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw IoError(path + ": no such file");
  if (access(path.c_str(), R_OK) != 0) throw IoError(path + ": cannot read");
  htri_t is = H5Fis_hdf5(path.c_str());
  if (is <= 0) throw InputError(path + ": not an HDF5 file (expected a slipbench results file)");
  try {
    impl_->file = std::make_unique<H5::H5File>(path, H5F_ACC_RDONLY);
    H5::H5File& f = *impl_->file;
    if (!f.attrExists("format") || get_str_attr(f, "format") != "slipbench-results")
      throw InputError(path +
                       ": an HDF5 file but not a slipbench results file (attribute "
                       "format != \"slipbench-results\")");
    const int ver = get_num_attr<int>(f, "format_version", H5::PredType::NATIVE_INT);
    if (ver != kFormatVersion)
      throw InputError(path + ": results format_version " + std::to_string(ver) +
                       " is not supported (this slipbench reads " + std::to_string(kFormatVersion) +
                       ")");
    ResultsMeta& m = impl_->meta;
    m.version = get_str_attr(f, "slipbench_version");
    m.created = get_str_attr(f, "created");
    m.seed = get_num_attr<std::uint64_t>(f, "seed", H5::PredType::NATIVE_UINT64);
    m.runs_planned = get_num_attr<std::int64_t>(f, "runs_planned", H5::PredType::NATIVE_INT64);
    m.shard = get_str_attr(f, "shard");
    m.complete = get_num_attr<int>(f, "complete", H5::PredType::NATIVE_INT) != 0;
    {
      H5::DataSet s = f.openDataSet("study");
      s.read(m.study_text, s.getStrType());
    }
    if (!f.nameExists("runs") || !f.nameExists("study"))
      throw InputError(path + ": slipbench results file without /runs or /study (damaged)");
    impl_->runs = std::make_unique<H5::DataSet>(f.openDataSet("runs"));
    impl_->schema = RowSchema::standard();
    // The file's compound must hold every field of ours, same names.
    const H5::CompType ft = impl_->runs->getCompType();
    if (static_cast<size_t>(ft.getNmembers()) != impl_->schema.fields().size())
      throw InputError(path + ": /runs has " + std::to_string(ft.getNmembers()) +
                       " fields, this slipbench expects " +
                       std::to_string(impl_->schema.fields().size()));
    for (const RowField& fd : impl_->schema.fields())
      if (ft.getMemberIndex(fd.name) < 0)
        throw InputError(path + ": /runs lacks field '" + fd.name + "'");
    impl_->type = std::make_unique<H5::CompType>(compound(impl_->schema));
    hsize_t n = 0;
    impl_->runs->getSpace().getSimpleExtentDims(&n);
    impl_->n = static_cast<long>(n);
  } catch (const H5::Exception& e) {
    throw InputError(path + ": damaged or foreign results file: " + e.getDetailMsg());
  }
}

ResultsReader::~ResultsReader() = default;
const ResultsMeta& ResultsReader::meta() const {
  return impl_->meta;
}
const RowSchema& ResultsReader::schema() const {
  return impl_->schema;
}
long ResultsReader::rows() const {
  return impl_->n;
}

void ResultsReader::read(long first, long count, std::vector<unsigned char>& buf) const {
  buf.resize(static_cast<size_t>(count) * impl_->schema.row_size());
  if (count <= 0) return;
  try {
    H5::DataSpace fs = impl_->runs->getSpace();
    const hsize_t start = first, cnt = count;
    fs.selectHyperslab(H5S_SELECT_SET, &cnt, &start);
    H5::DataSpace ms(1, &cnt);
    impl_->runs->read(buf.data(), *impl_->type, ms, fs);
  } catch (const H5::Exception& e) {
    throw InputError(impl_->path + ": damaged /runs: " + e.getDetailMsg());
  }
}

std::vector<long> ResultsReader::trajectory_indices() const {
  std::vector<long> v;
  try {
    if (!impl_->file->nameExists("trajectories")) return v;
    H5::Group g = impl_->file->openGroup("trajectories");
    for (hsize_t i = 0; i < g.getNumObjs(); ++i) {
      const std::string n = g.getObjnameByIdx(i);
      if (n.rfind("run_", 0) == 0) v.push_back(std::stol(n.substr(4)));
    }
  } catch (const H5::Exception&) {
  }
  return v;
}

}  // namespace slipbench
