#include "slipbench/io/results_file.hpp"

#include <H5Cpp.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <functional>

#include "h5_attr.hpp"
#include "io/journal.hpp"
#include "io/results_file_internal.hpp"
#include "io/trajectory_file_internal.hpp"
#include "slipbench/sim/simulation.hpp"
#include "util/file_safety.hpp"

namespace slipbench {

namespace {

// 2: every string fixed-length (attributes and /study), HDF5 1.10 object
//    formats, Fletcher-32 on /runs, study_fnv1a. (1 had variable-length
//    strings, which live in the unchecksummed global heap: a flipped bit there
//    crashes libhdf5 on read.)
// 3: /runs read by field name; adds the u.<key> coordinates of every run and
//    a strategy's own columns, and the `strategy` attribute. Files of
//    format 2 are still read (no u columns; strategy "sample").
constexpr int kFormatVersion = 4;
// Larger study texts than this are stored contiguously (not in the header).
constexpr std::size_t kCompactStudy = 60000;
constexpr hsize_t kChunkRows = 256;

void insert_member(H5::CompType& ct, const RowField& f) {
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

H5::CompType compound(const RowSchema& s) {
  H5::CompType ct(s.row_size());
  for (const RowField& f : s.fields()) insert_member(ct, f);
  return ct;
}

using h5::put_num_attr;
using h5::put_str_attr;  // fixed-length strings only (h5_attr.hpp says why)

// Thrown by the readers below; the ResultsReader adds the path.
struct NotOurs : std::runtime_error {
  using std::runtime_error::runtime_error;
};
[[noreturn]] void not_ours(const std::string& why) {
  throw NotOurs(why);
}

std::string fixed_string(const H5::AbstractDs& a, const std::string& what,
                         const std::function<void(const H5::StrType&, char*)>& read) {
  if (a.getTypeClass() != H5T_STRING) not_ours(what + " is not a string");
  const H5::StrType t = a.getStrType();
  if (t.isVariableStr())
    not_ours(what + " is a variable-length string (not written by this slipbench)");
  if (a.getSpace().getSimpleExtentNpoints() != 1) not_ours(what + " is not a scalar");
  const std::size_t n = t.getSize();
  if (n > (64u << 20)) not_ours(what + " is implausibly long");
  std::string v(n, '\0');
  read(t, v.data());
  v.resize(std::strlen(v.c_str()));  // null padding
  return v;
}

std::string get_str_attr(const H5::H5Object& o, const std::string& name) {
  if (!o.attrExists(name)) not_ours("attribute '" + name + "' is missing");
  const H5::Attribute a = o.openAttribute(name);
  return fixed_string(a, "attribute '" + name + "'",
                      [&](const H5::StrType& t, char* p) { a.read(t, p); });
}
template <class T>
T get_num_attr(const H5::H5Object& o, const std::string& name, const H5::PredType& t) {
  if (!o.attrExists(name)) not_ours("attribute '" + name + "' is missing");
  const H5::Attribute a = o.openAttribute(name);
  if (a.getTypeClass() != H5T_INTEGER || a.getSpace().getSimpleExtentNpoints() != 1)
    not_ours("attribute '" + name + "' is not an integer");
  T v{};
  a.read(t, &v);
  return v;
}

// ResultsReader's constructor, by concern: the path, the attributes and
// /study, the fields of /runs, its storage layout and its size. Each throws
// InputError (IoError for the path) naming `path`; HDF5's own exceptions
// and NotOurs escape to the constructor, which names the file damaged or
// foreign. The constructor runs them in this order, each assuming what the
// ones before it checked: a file is refused for the first thing wrong with it.

// Before HDF5 opens the file: a missing file, a directory, no permission
// and a file that is not HDF5 each get their own message (HDF5's would be
// one "unable to open file" for all four).
void check_results_path(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw IoError(path + ": no such file");
  if (!std::filesystem::is_regular_file(path, ec))
    throw InputError(path + ": not a regular file (expected a slipbench results file)");
  if (access(path.c_str(), R_OK) != 0) throw IoError(path + ": cannot read");
  htri_t is = H5Fis_hdf5(path.c_str());
  if (is <= 0) throw InputError(path + ": not an HDF5 file (expected a slipbench results file)");
}

// The `format` and `format_version` attributes, read before any other: an
// HDF5 file that is not ours, or ours in a format this slipbench does not
// read, is refused as such, not for whichever attribute it happens to lack.
int checked_format_version(const H5::H5File& f, const std::string& path) {
  if (!f.attrExists("format") || f.openAttribute("format").getTypeClass() != H5T_STRING ||
      f.openAttribute("format").getStrType().isVariableStr() ||
      get_str_attr(f, "format") != "slipbench-results")
    throw InputError(path +
                     ": an HDF5 file but not a slipbench results file (attribute "
                     "format != \"slipbench-results\")");
  const int ver = get_num_attr<int>(f, "format_version", H5::PredType::NATIVE_INT);
  if (ver == 1)
    throw InputError(path +
                     ": results format_version 1 (an earlier slipbench, unchecksummed "
                     "strings) is no longer read; re-run the study");
  if (ver != kFormatVersion && ver != 3 && ver != 2)
    throw InputError(path + ": results format_version " + std::to_string(ver) +
                     " is not supported (this slipbench reads 2 to " +
                     std::to_string(kFormatVersion) + ")");
  return ver;
}

// The file's attributes and /study, with the checks that need only them:
// /study against its checksum (contiguous data has none of its own) and a
// runs_planned that can bound the table.
ResultsMeta read_meta(const H5::H5File& f, const std::string& path) {
  ResultsMeta m;
  m.format_version = checked_format_version(f, path);
  m.version = get_str_attr(f, "slipbench_version");
  m.created = get_str_attr(f, "created");
  m.seed = get_num_attr<std::uint64_t>(f, "seed", H5::PredType::NATIVE_UINT64);
  m.runs_planned = get_num_attr<std::int64_t>(f, "runs_planned", H5::PredType::NATIVE_INT64);
  m.shard = get_str_attr(f, "shard");
  if (f.attrExists("strategy")) m.strategy = get_str_attr(f, "strategy");
  m.complete = get_num_attr<int>(f, "complete", H5::PredType::NATIVE_INT) != 0;
  if (!f.nameExists("runs") || !f.nameExists("study"))
    throw InputError(path + ": slipbench results file without /runs or /study (damaged)");
  {
    const H5::DataSet s = f.openDataSet("study");
    m.study_text = fixed_string(s, "/study", [&](const H5::StrType& t, char* p) { s.read(p, t); });
  }
  if (get_str_attr(f, "study_fnv1a") != study_checksum(m.study_text))
    throw InputError(path + ": /study does not match its checksum (damaged file)");
  if (m.runs_planned < 0) throw InputError(path + ": runs_planned < 0 (damaged file)");
  return m;
}

// Whether /runs (of type `ft`) holds our field `fd`. Absent is allowed only
// for a field added after 0.1.0 (RowField::optional: it reads as "not
// recorded"). Present, it must be of our class and no variable-length
// string (whose bytes would be read through the unchecksummed global heap).
bool has_our_field(const H5::CompType& ft, const RowField& fd, const std::string& path) {
  int mi = -1;
  try {
    mi = ft.getMemberIndex(fd.name);
  } catch (const H5::Exception&) {
    mi = -1;
  }
  if (mi < 0) {
    if (!fd.optional) throw InputError(path + ": /runs lacks field '" + fd.name + "'");
    return false;
  }
  const H5T_class_t want = fd.kind == RowField::Kind::kStr   ? H5T_STRING
                           : fd.kind == RowField::Kind::kF64 ? H5T_FLOAT
                                                             : H5T_INTEGER;
  if (ft.getMemberClass(static_cast<unsigned>(mi)) != want ||
      (want == H5T_STRING && ft.getMemberStrType(static_cast<unsigned>(mi)).isVariableStr()))
    throw InputError(path + ": /runs field '" + fd.name + "' has another type than ours");
  // A wider string would be cut on conversion: a silently different value.
  if (want == H5T_STRING && ft.getMemberStrType(static_cast<unsigned>(mi)).getSize() > fd.size)
    throw InputError(path + ": /runs field '" + fd.name + "' is wider than this slipbench reads");
  return true;
}

// The fields the reader's rows hold: `fields` is ours then the file's other
// numeric fields; `present` which of them the file has (the memory type
// reads only those); `missing` the indices of ours it lacks.
struct RunsFields {
  std::vector<RowField> fields;
  std::vector<bool> present;
  std::vector<int> missing;  // our fields the file lacks (written before they existed)
};

// Fields are matched by name (HDF5 converts compound members by name): the
// file must hold every field of `ours` but the optional ones; fields we do
// not know (a later slipbench's) are not read, but the numeric ones (u.<key>
// and a strategy's columns) are, in file order.
RunsFields match_runs_fields(const H5::CompType& ft, const RowSchema& ours,
                             const std::string& path) {
  RunsFields r;
  r.fields = ours.fields();
  r.present.assign(r.fields.size(), false);
  for (std::size_t i = 0; i < r.fields.size(); ++i) {
    if (has_our_field(ft, r.fields[i], path))
      r.present[i] = true;
    else
      r.missing.push_back(static_cast<int>(i));
  }
  for (int mi = 0; mi < ft.getNmembers(); ++mi) {
    const std::string name = ft.getMemberName(static_cast<unsigned>(mi));
    if (ours.find(name) >= 0) continue;
    const H5T_class_t c = ft.getMemberClass(static_cast<unsigned>(mi));
    if (r.fields.size() >= ours.fields().size() + 4096)
      throw InputError(path + ": /runs has more than 4096 fields beyond ours (not ours)");
    if (c == H5T_FLOAT)
      r.fields.push_back({name, RowField::Kind::kF64, 8, 0});
    else if (c == H5T_INTEGER)
      r.fields.push_back({name, RowField::Kind::kI64, 8, 0});
    else
      continue;
    r.present.push_back(true);
  }
  return r;
}

// Our layout of /runs exactly: chunks of kChunkRows rows (a forged chunk of
// millions of rows would be allocated whole by HDF5 on the first read) and a
// Fletcher-32 checksum on each (a flipped bit fails the read).
void check_runs_layout(const H5::DataSet& runs, const std::string& path) {
  const H5::DSetCreatPropList pl = runs.getCreatePlist();
  hsize_t chunk = 0;
  if (pl.getLayout() != H5D_CHUNKED || pl.getChunk(1, &chunk) != 1 || chunk != kChunkRows)
    throw InputError(path + ": /runs is not stored in chunks of " + std::to_string(kChunkRows) +
                     " rows (not written by this slipbench)");
  bool fletcher = false;
  for (int i = 0; i < pl.getNfilters(); ++i) {
    unsigned flags = 0, cd[8];
    size_t ncd = 8;
    char name[64];
    unsigned config = 0;
    fletcher |= pl.getFilter(i, flags, ncd, cd, sizeof name, name, config) == H5Z_FILTER_FLETCHER32;
  }
  if (!fletcher) throw InputError(path + ": /runs has no Fletcher-32 checksums");
}

// The rows of /runs: a 1-D table of at most runs_planned rows (each row is
// a run of the study, stored once).
long runs_rows(const H5::DataSet& runs, long runs_planned, const std::string& path) {
  hsize_t n = 0;
  const H5::DataSpace sp = runs.getSpace();
  if (sp.getSimpleExtentNdims() != 1) throw InputError(path + ": /runs is not a table");
  sp.getSimpleExtentDims(&n);
  const long rows = static_cast<long>(n);
  if (rows > runs_planned)
    throw InputError(path + ": /runs has " + std::to_string(rows) + " rows but runs_planned = " +
                     std::to_string(runs_planned) + " (damaged file)");
  return rows;
}

}  // namespace

std::string study_checksum(const std::string& text) {
  char b[20];
  std::snprintf(b, sizeof b, "%016llx",
                static_cast<unsigned long long>(fnv1a(text.data(), text.size())));
  return b;
}

bool hdf5_close_failed() {
  return h5::hdf5_close_failed_flag();
}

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
  std::unique_ptr<AtomicOutput> out;
  RowSchema schema;
  std::unique_ptr<H5::H5File> file;
  std::unique_ptr<H5::DataSet> runs;
  std::unique_ptr<H5::CompType> type;
  hsize_t n = 0;
  bool committed = false;
};

ResultsWriter::ResultsWriter(const std::string& path, const ResultsMeta& meta,
                             const RowSchema& schema, bool replace)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->out = std::make_unique<AtomicOutput>(path, replace);
  impl_->tmp = impl_->out->temp_path();
  impl_->schema = schema;
  H5::Exception::dontPrint();
  try {
    // The HDF5 1.10 object formats: superblock v3, object headers v2 and the
    // extensible-array chunk index carry checksums, so a damaged header,
    // attribute or index is detected on open or read (the 1.0 formats and
    // the v1 B-tree have none). Readable by HDF5 >= 1.10 (h5py on Debian 12).
    H5::FileAccPropList fapl;
    fapl.setLibverBounds(H5F_LIBVER_V110, H5F_LIBVER_LATEST);
    impl_->file = std::make_unique<H5::H5File>(impl_->tmp, H5F_ACC_TRUNC,
                                               H5::FileCreatPropList::DEFAULT, fapl);
    H5::H5File& f = *impl_->file;
    put_str_attr(f, "format", "slipbench-results");
    put_num_attr<int>(f, "format_version", H5::PredType::NATIVE_INT, kFormatVersion);
    put_str_attr(f, "slipbench_version", meta.version.empty() ? SLIPBENCH_VERSION : meta.version);
    put_str_attr(f, "created", meta.created.empty() ? utc_now() : meta.created);
    put_num_attr<std::uint64_t>(f, "seed", H5::PredType::NATIVE_UINT64, meta.seed);
    put_num_attr<std::int64_t>(f, "runs_planned", H5::PredType::NATIVE_INT64, meta.runs_planned);
    put_str_attr(f, "shard", meta.shard);
    put_str_attr(f, "strategy", meta.strategy);
    put_num_attr<int>(f, "complete", H5::PredType::NATIVE_INT, meta.complete ? 1 : 0);
    // /study is stored in the object header when short, but contiguous data
    // has no checksum of its own: this one covers it.
    put_str_attr(f, "study_fnv1a", study_checksum(meta.study_text));
    {
      const std::string& txt = meta.study_text;
      const H5::StrType str(H5::PredType::C_S1, std::max<std::size_t>(1, txt.size()));
      str.setStrpad(H5T_STR_NULLPAD);
      H5::DSetCreatPropList sl;
      if (txt.size() < kCompactStudy) sl.setLayout(H5D_COMPACT);  // in the checksummed header
      H5::DataSet s = f.createDataSet("study", str, H5::DataSpace(H5S_SCALAR), sl);
      s.write(txt.data(), str);
    }
    impl_->type = std::make_unique<H5::CompType>(compound(schema));
    const hsize_t dims = 0, maxdims = H5S_UNLIMITED;
    H5::DataSpace sp(1, &dims, &maxdims);
    H5::DSetCreatPropList pl;
    pl.setChunk(1, &kChunkRows);
    pl.setDeflate(4);
    // Every chunk of /runs checksummed (after compression): a flipped bit in
    // the table fails the read instead of changing a result.
    pl.setFletcher32();
    impl_->runs = std::make_unique<H5::DataSet>(f.createDataSet("runs", *impl_->type, sp, pl));
  } catch (const H5::Exception& e) {
    throw IoError(path + ": cannot create results file: " + e.getDetailMsg());
  }
}

ResultsWriter::~ResultsWriter() {
  if (!impl_->committed) {
    try {
      impl_->runs.reset();
      h5::close_once(impl_->file);
    } catch (...) {
    }
    impl_->out.reset();  // removes the temporary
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

void ResultsWriter::set_stored_order(const std::vector<long>& order, const std::string& rule,
                                     double u_tolerance) {
  if (order.empty()) return;
  try {
    H5::Group g = impl_->file->openGroup("trajectories");
    const std::vector<std::int64_t> v(order.begin(), order.end());
    const hsize_t n = v.size();
    g.createAttribute("order", H5::PredType::STD_I64LE, H5::DataSpace(1, &n))
        .write(H5::PredType::NATIVE_INT64, v.data());
    h5::put_str_attr(g, "rule", rule);
    h5::put_num_attr(g, "u_tolerance", H5::PredType::IEEE_F64LE, u_tolerance);
  } catch (const H5::Exception& e) {
    throw IoError(impl_->path + ": write failed: " + e.getDetailMsg());
  }
}

void ResultsWriter::add_table(const std::string& name, const std::vector<std::string>& columns,
                              const std::vector<double>& values,
                              const std::vector<std::pair<std::string, std::string>>& attrs) {
  const std::size_t nc = columns.size();
  if (nc == 0 || values.size() % nc != 0)
    throw std::logic_error("ResultsWriter::add_table: values do not fill the columns");
  try {
    H5::CompType ct(8 * nc);
    for (std::size_t c = 0; c < nc; ++c)
      ct.insertMember(columns[c], 8 * c, H5::PredType::NATIVE_DOUBLE);
    const hsize_t n = values.size() / nc, maxn = H5S_UNLIMITED;
    H5::DSetCreatPropList pl;
    pl.setChunk(1, &kChunkRows);
    pl.setDeflate(4);
    pl.setFletcher32();
    H5::DataSet ds = impl_->file->createDataSet(name, ct, H5::DataSpace(1, &n, &maxn), pl);
    if (n) ds.write(values.data(), ct);
    for (const auto& [k, v] : attrs) put_str_attr(ds, k, v);
  } catch (const H5::Exception& e) {
    throw IoError(impl_->path + ": write failed: " + e.getDetailMsg());
  }
}

void ResultsWriter::commit() {
  try {
    impl_->runs->close();
    impl_->runs.reset();
    h5::close_once(impl_->file);
  } catch (const H5::Exception& e) {
    throw IoError(impl_->path + ": close failed (disk full?): " + e.getDetailMsg());
  }
  impl_->out->commit();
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
  int f_outcome = -1;
  std::vector<int> missing;  // our fields the file lacks (written before they existed)
  // Where the last read ended and its last index (the order check).
  mutable long next_row = 0, last_index = -1;
};

ResultsReader::ResultsReader(const std::string& path) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  check_path(path);  // "f.h5\0x" would read f.h5
  H5::Exception::dontPrint();
  check_results_path(path);
  try {
    impl_->file = std::make_unique<H5::H5File>(path, H5F_ACC_RDONLY);
    impl_->meta = read_meta(*impl_->file, path);
    impl_->runs = std::make_unique<H5::DataSet>(impl_->file->openDataSet("runs"));
    impl_->schema = RowSchema::standard();
    RunsFields rf = match_runs_fields(impl_->runs->getCompType(), impl_->schema, path);
    impl_->missing = std::move(rf.missing);
    impl_->schema = RowSchema(std::move(rf.fields));
    impl_->f_outcome = impl_->schema.find("outcome");
    // The memory type holds only the members the file has: HDF5 converts
    // by name, and a field it lacks is cleared on every read instead.
    H5::CompType mt(impl_->schema.row_size());
    for (std::size_t i = 0; i < rf.present.size(); ++i)
      if (rf.present[i]) insert_member(mt, impl_->schema.fields()[i]);
    impl_->type = std::make_unique<H5::CompType>(mt);
    check_runs_layout(*impl_->runs, path);
    impl_->n = runs_rows(*impl_->runs, impl_->meta.runs_planned, path);
  } catch (const H5::Exception& e) {
    throw InputError(path + ": damaged or foreign results file: " + e.getDetailMsg());
  } catch (const NotOurs& e) {
    throw InputError(path + ": damaged or foreign results file: " + e.what());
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
  for (long j = 0; j < count; ++j)
    for (const int f : impl_->missing)
      impl_->schema.clear(buf.data() + j * impl_->schema.row_size(), f);
  // Rows are stored in strictly increasing index within [0, runs_planned):
  // checked on every block, against the block before when read in order.
  // Every outcome is one of ours (docs/MODEL.md 9): any other text would be
  // counted and printed as an outcome by every command (a flipped bit in
  // the table fails its checksum, but a row rewritten with the checksums
  // recomputed does not), and no later format may add one unseen.
  const RowSchema& s = impl_->schema;
  const std::vector<std::string>& outcomes = outcome_names();
  long prev = first == impl_->next_row ? impl_->last_index : -1;
  for (long j = 0; j < count; ++j) {
    const unsigned char* row = buf.data() + j * s.row_size();
    const long idx = s.index(row);
    // Built only for a message: reads of a million rows make no strings.
    const auto where = [&] { return impl_->path + ": /runs row " + std::to_string(first + j); };
    if (idx <= prev || idx >= impl_->meta.runs_planned)
      throw InputError(where() + " has index " + std::to_string(idx) +
                       (idx >= impl_->meta.runs_planned ? " >= runs_planned" : " out of order") +
                       " (damaged file)");
    const std::string_view outcome = s.text_view(row, impl_->f_outcome);
    if (std::find(outcomes.begin(), outcomes.end(), outcome) == outcomes.end()) {
      std::string allowed;
      for (const std::string& o : outcomes) allowed += (allowed.empty() ? "" : ", ") + o;
      throw InputError(where() + " (run " + std::to_string(idx) + ") has outcome '" +
                       std::string(outcome) + "'; allowed: " + allowed +
                       " (damaged file, or not ours)");
    }
    prev = idx;
  }
  impl_->next_row = first + count;
  impl_->last_index = prev;
}

bool ResultsReader::has_field(const std::string& name) const {
  const int i = impl_->schema.find(name);
  return i >= 0 &&
         std::find(impl_->missing.begin(), impl_->missing.end(), i) == impl_->missing.end();
}

std::vector<long> ResultsReader::trajectory_indices() const {
  std::vector<long> v;
  try {
    // Absent (study.trajectories = 0) lists none; a group that is there but
    // cannot be read (a failed header checksum: one flipped bit) is damage,
    // never "no trajectories", which would send a reader to replay runs the
    // file does hold.
    if (!impl_->file->nameExists("trajectories")) return v;
    H5::Group g = impl_->file->openGroup("trajectories");
    for (hsize_t i = 0; i < g.getNumObjs(); ++i) {
      const std::string n = g.getObjnameByIdx(i);
      if (n.rfind("run_", 0) != 0) continue;
      // Only run_<index> (what write_trajectory_group names): anything else
      // under /trajectories is not ours, and a file that is not ours is
      // refused by name (std::stol would have escaped as a bare "stol").
      const std::string d = n.substr(4);
      if (d.empty() || d.size() > 18 || d.find_first_not_of("0123456789") != std::string::npos)
        throw InputError(impl_->path + ": /trajectories/" + one_line_message(n) +
                         " is not a stored run (expected run_<index>); not a slipbench file?");
      v.push_back(std::stol(d));
    }
  } catch (const H5::Exception& e) {
    throw InputError(impl_->path + ": /trajectories is damaged: " + h5::error_text(e));
  }
  return v;
}

std::vector<long> ResultsReader::trajectory_order() const {
  std::vector<long> stored = trajectory_indices();
  std::vector<long> order;
  try {
    if (stored.empty() || !impl_->file->openGroup("trajectories").attrExists("order")) return order;
    const H5::Attribute a = impl_->file->openGroup("trajectories").openAttribute("order");
    const hssize_t n = a.getSpace().getSimpleExtentNpoints();
    if (a.getTypeClass() == H5T_INTEGER && n == static_cast<hssize_t>(stored.size())) {
      std::vector<std::int64_t> v(static_cast<std::size_t>(n));
      a.read(H5::PredType::NATIVE_INT64, v.data());
      order.assign(v.begin(), v.end());
    }
  } catch (const H5::Exception& e) {
    throw InputError(impl_->path + ": /trajectories is damaged: " + h5::error_text(e));
  }
  std::vector<long> a = order, b = stored;
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  if (a != b)
    throw InputError(impl_->path +
                     ": /trajectories attribute 'order' does not list exactly the stored runs "
                     "(expected an int64 list of the run_K groups' indices)");
  return order;
}

std::string ResultsReader::trajectory_rule() const {
  try {
    if (!impl_->file->nameExists("trajectories")) return {};
    const H5::Group g = impl_->file->openGroup("trajectories");
    return g.attrExists("rule") ? get_str_attr(g, "rule") : std::string();
  } catch (const H5::Exception& e) {
    throw InputError(impl_->path + ": /trajectories is damaged: " + h5::error_text(e));
  } catch (const NotOurs& e) {
    throw InputError(impl_->path + ": /trajectories attribute 'rule': " + e.what());
  }
}

}  // namespace slipbench
