#include "study/hdf5_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>
#include <fstream>
#include <sstream>
#include <system_error>

#include "study/fnv1a.hpp"

namespace study {
namespace h5 {
namespace {

// The most specific message on HDF5's error stack ("truncated file: eof = ...",
// "object 'time' doesn't exist"), then the stack is cleared for the next call.
std::string innermost_hdf5_message() {
  std::string msg;
  auto walk = [](unsigned n, const H5E_error2_t* e, void* data) -> herr_t {
    if (n == 0 && e->desc) *static_cast<std::string*>(data) = e->desc;
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk, &msg);
  H5Eclear2(H5E_DEFAULT);
  return msg;
}

[[noreturn]] void throw_error(const char* op, const std::string& file, const std::string& object) {
  std::string what = std::string("HDF5 ") + op + " failed (file '" + file + "'";
  if (!object.empty()) what += ", object '" + object + "'";
  what += ")";
  const std::string detail = innermost_hdf5_message();
  if (!detail.empty()) what += ": " + detail;
  throw Hdf5Error(what);
}

// Memory / file type and type class per element type. Files are little-endian whatever
// the host, so they move between machines unchanged.
template <class T>
struct Type;
template <>
struct Type<double> {
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
  static hid_t file() { return H5T_IEEE_F64LE; }
  static constexpr H5T_class_t cls = H5T_FLOAT;
};
template <>
struct Type<std::uint8_t> {
  static hid_t mem() { return H5T_NATIVE_UINT8; }
  static hid_t file() { return H5T_STD_U8LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <>
struct Type<std::uint32_t> {
  static hid_t mem() { return H5T_NATIVE_UINT32; }
  static hid_t file() { return H5T_STD_U32LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <>
struct Type<std::int64_t> {
  static hid_t mem() { return H5T_NATIVE_INT64; }
  static hid_t file() { return H5T_STD_I64LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};

Handle vlen_string_type(H5T_cset_t cset) {
  Handle t(H5Tcopy(H5T_C_S1), H5Tclose);
  if (!t.valid() || H5Tset_size(t.get(), H5T_VARIABLE) < 0 || H5Tset_cset(t.get(), cset) < 0)
    throw_error("H5Tcopy/H5Tset_size (string type)", "", "");
  return t;
}

}  // namespace

std::unique_lock<std::recursive_mutex> lock() {
  static std::recursive_mutex m;
  return std::unique_lock<std::recursive_mutex>(m);
}

void silence_errors() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

bool is_hdf5(const std::string& path) {
  silence_errors();
  const htri_t r = H5Fis_hdf5(path.c_str());
  H5Eclear2(H5E_DEFAULT);
  return r > 0;
}

std::string unreadable_reason(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd >= 0) {
    ::close(fd);
    return "";
  }
  const int err = errno;
  if (err == ENOENT) return "";
  return std::generic_category().message(err);
}

// ---- The seal (hdf5_file.hpp) -------------------------------------------------------------

namespace {

constexpr unsigned char kHdf5Signature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
constexpr char kSealMagic[] = "tumbler-hdf5-seal 1\n";

std::string seal_text(std::uint64_t bytes, std::uint64_t hash) {
  return std::string(kSealMagic) + "bytes " + std::to_string(bytes) + "\nfnv1a64 " + hex16(hash) + "\n";
}

}  // namespace

void seal_image(std::vector<unsigned char>& image) {
  auto starts_with_signature = [&](std::size_t at) {
    return image.size() >= at + sizeof kHdf5Signature &&
           std::equal(std::begin(kHdf5Signature), std::end(kHdf5Signature), image.begin() + static_cast<std::ptrdiff_t>(at));
  };
  if (starts_with_signature(0)) {
    image.insert(image.begin(), kSealBytes, static_cast<unsigned char>(0));  // the block, in front
  } else if (!starts_with_signature(kSealBytes)) {
    throw std::logic_error("seal_image: not an HDF5 image, nor one behind a block of " + std::to_string(kSealBytes) +
                           " bytes");
  }
  const std::string_view body(reinterpret_cast<const char*>(image.data()) + kSealBytes, image.size() - kSealBytes);
  const std::string text = seal_text(image.size(), fnv1a_64(body));
  std::fill(image.begin(), image.begin() + kSealBytes, static_cast<unsigned char>(0));
  std::copy(text.begin(), text.end(), image.begin());
}

std::string seal_mismatch(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::system_error(errno, std::generic_category(), "cannot open '" + path + "'");
  char head[kSealBytes] = {};
  in.read(head, kSealBytes);
  // A read error is no damage (a short file is): the file must not be judged by it.
  if (in.bad()) throw std::system_error(errno, std::generic_category(), "cannot read '" + path + "'");
  const std::size_t got = static_cast<std::size_t>(in.gcount());
  // The HDF5 signature at the first byte: no user block, no seal.
  if (got >= sizeof kHdf5Signature && std::equal(std::begin(kHdf5Signature), std::end(kHdf5Signature),
                                                 reinterpret_cast<const unsigned char*>(head))) {
    return "";
  }
  if (got < kSealBytes) return "it is " + std::to_string(got) + " bytes long, shorter than its seal";
  const std::string_view block(head, kSealBytes);
  if (block.substr(0, sizeof kSealMagic - 1) != kSealMagic) {
    return "its first " + std::to_string(kSealBytes) + " bytes are not the seal this program writes";
  }
  // bytes N, fnv1a64 H, exactly as seal_text writes them.
  std::uint64_t bytes = 0;
  std::size_t at = sizeof kSealMagic - 1;
  const std::string_view bytes_key = "bytes ";
  bool ok = block.substr(at, bytes_key.size()) == bytes_key;
  at += bytes_key.size();
  std::size_t digits = 0;
  while (ok && at < block.size() && block[at] >= '0' && block[at] <= '9' && digits < 19) {
    bytes = bytes * 10 + static_cast<std::uint64_t>(block[at] - '0');
    ++at, ++digits;
  }
  const std::string_view hash_key = "\nfnv1a64 ";
  ok = ok && digits > 0 && block.substr(at, hash_key.size()) == hash_key;
  at += hash_key.size();
  const std::string written(ok ? block.substr(at, 16) : std::string_view{});
  ok = ok && written.size() == 16 && block.substr(at + 16, 1) == "\n";
  // The rest of the block is zeros, as seal_image leaves it: every byte of the file is
  // checked, none may change unseen.
  ok = ok && std::all_of(block.begin() + static_cast<std::ptrdiff_t>(at + 17), block.end(), [](char c) { return c == 0; });
  if (!ok) return "its seal is not readable";
  std::uint64_t h = kFnv1aBasis, size = kSealBytes;
  std::vector<char> chunk(1 << 16);
  while (in.read(chunk.data(), static_cast<std::streamsize>(chunk.size())) || in.gcount() > 0) {
    const std::size_t n = static_cast<std::size_t>(in.gcount());
    h = fnv1a_64(std::string_view(chunk.data(), n), h);
    size += n;
  }
  if (in.bad()) throw std::system_error(errno, std::generic_category(), "cannot read '" + path + "'");
  if (size != bytes) {
    return "its seal says " + std::to_string(bytes) + " bytes, the file has " + std::to_string(size);
  }
  if (hex16(h) != written) return "its bytes do not match the checksum in its seal";
  return "";
}

// ---- Handle, Dataspace -------------------------------------------------------------------

Handle::Handle(Handle&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = H5I_INVALID_HID; }

Handle& Handle::operator=(Handle&& o) noexcept {
  if (this != &o) {
    close();
    id_ = o.id_;
    closer_ = o.closer_;
    o.id_ = H5I_INVALID_HID;
  }
  return *this;
}

herr_t Handle::close() noexcept {
  herr_t r = 0;
  if (id_ >= 0 && closer_) r = closer_(id_);
  id_ = H5I_INVALID_HID;
  return r;
}

Dataspace Dataspace::scalar() {
  Handle h(H5Screate(H5S_SCALAR), H5Sclose);
  if (!h.valid()) throw_error("H5Screate", "", "");
  return Dataspace(std::move(h));
}

Dataspace Dataspace::simple(const std::vector<hsize_t>& dims) {
  Handle h(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  if (!h.valid()) throw_error("H5Screate_simple", "", "");
  return Dataspace(std::move(h));
}

std::vector<hsize_t> Dataspace::dims() const {
  const int rank = H5Sget_simple_extent_ndims(id());
  if (rank < 0) throw_error("H5Sget_simple_extent_ndims", "", "");
  std::vector<hsize_t> d(static_cast<std::size_t>(rank));
  if (rank > 0 && H5Sget_simple_extent_dims(id(), d.data(), nullptr) < 0)
    throw_error("H5Sget_simple_extent_dims", "", "");
  return d;
}

// ---- Object: attributes ------------------------------------------------------------------

namespace {

// An error that is not a failed call (wrong type, rank, shape), in the same form.
[[noreturn]] void throw_mismatch(const std::string& file, const std::string& object,
                                 const std::string& what) {
  throw Hdf5Error("HDF5 file '" + file + "', object '" + object + "': " + what);
}

const char* class_name(H5T_class_t c) {
  switch (c) {
    case H5T_INTEGER: return "integer";
    case H5T_FLOAT: return "float";
    case H5T_STRING: return "string";
    default: return "other";
  }
}

// Creates (replacing) a scalar attribute of `file_type` and writes one value of `mem_type`.
void write_scalar_attribute(hid_t loc, const std::string& file, const std::string& object,
                            const std::string& name, hid_t file_type, hid_t mem_type,
                            const void* value) {
  const htri_t exists = H5Aexists(loc, name.c_str());
  if (exists < 0) throw_error("H5Aexists", file, object);
  if (exists > 0 && H5Adelete(loc, name.c_str()) < 0) throw_error("H5Adelete", file, object);
  Dataspace space = Dataspace::scalar();
  Handle attr(H5Acreate2(loc, name.c_str(), file_type, space.id(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  if (!attr.valid()) throw_error("H5Acreate2", file, object);
  if (H5Awrite(attr.get(), mem_type, value) < 0) throw_error("H5Awrite", file, object);
  if (attr.close() < 0) throw_error("H5Aclose", file, object);
}

struct OpenAttribute {
  Handle attr;
  Handle type;  // the attribute's file type
};

// Opens an attribute and checks it holds exactly one value of type class `cls`.
OpenAttribute open_scalar_attribute(hid_t loc, const std::string& file, const std::string& object,
                                    const std::string& name, H5T_class_t cls) {
  OpenAttribute a{Handle(H5Aopen(loc, name.c_str(), H5P_DEFAULT), H5Aclose), Handle()};
  if (!a.attr.valid()) throw_error("H5Aopen", file, object);
  a.type = Handle(H5Aget_type(a.attr.get()), H5Tclose);
  if (!a.type.valid()) throw_error("H5Aget_type", file, object);
  const H5T_class_t got = H5Tget_class(a.type.get());
  if (got != cls)
    throw_mismatch(file, object, std::string("attribute is of class ") + class_name(got) +
                                     ", expected " + class_name(cls));
  Handle space(H5Aget_space(a.attr.get()), H5Sclose);
  if (!space.valid()) throw_error("H5Aget_space", file, object);
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n != 1)
    throw_mismatch(file, object, "attribute holds " + std::to_string(n) + " values, expected 1");
  return a;
}

}  // namespace

std::string Object::child_path(const std::string& name) const {
  return path_ == "/" ? "/" + name : path_ + "/" + name;
}

void Object::fail(const char* op, const std::string& object) const {
  throw_error(op, file_, object);
}

bool Object::has_attribute(const std::string& name) const {
  const htri_t r = H5Aexists(id(), name.c_str());
  check(r, "H5Aexists", path_ + "@" + name);
  return r > 0;
}

void Object::write_string_attribute(const std::string& name, const std::string& value) {
  Handle type = vlen_string_type(H5T_CSET_UTF8);
  const char* p = value.c_str();
  write_scalar_attribute(id(), file_, path_ + "@" + name, name, type.get(), type.get(), &p);
}

void Object::write_double_attribute(const std::string& name, double value) {
  write_scalar_attribute(id(), file_, path_ + "@" + name, name, H5T_IEEE_F64LE,
                         H5T_NATIVE_DOUBLE, &value);
}

void Object::write_int64_attribute(const std::string& name, std::int64_t value) {
  write_scalar_attribute(id(), file_, path_ + "@" + name, name, H5T_STD_I64LE, H5T_NATIVE_INT64,
                         &value);
}

std::string Object::read_string_attribute(const std::string& name) const {
  const std::string object = path_ + "@" + name;
  OpenAttribute a = open_scalar_attribute(id(), file_, object, name, H5T_STRING);
  const H5T_cset_t cset = H5Tget_cset(a.type.get());
  if (cset < 0) fail("H5Tget_cset", object);
  const htri_t vlen = H5Tis_variable_str(a.type.get());
  if (vlen < 0) fail("H5Tis_variable_str", object);
  if (vlen > 0) {
    Handle mem = vlen_string_type(cset);
    char* p = nullptr;
    check(H5Aread(a.attr.get(), mem.get(), &p), "H5Aread", object);
    std::string s = p ? p : "";
    H5free_memory(p);
    return s;
  }
  // Fixed length (written by other tools): read the padded bytes, stop at the first NUL.
  const std::size_t size = H5Tget_size(a.type.get());
  if (size == 0) fail("H5Tget_size", object);
  Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
  if (!mem.valid()) fail("H5Tcopy", object);
  check(H5Tset_size(mem.get(), size), "H5Tset_size", object);
  check(H5Tset_cset(mem.get(), cset), "H5Tset_cset", object);
  std::vector<char> buf(size + 1, '\0');
  check(H5Aread(a.attr.get(), mem.get(), buf.data()), "H5Aread", object);
  return std::string(buf.data());
}

double Object::read_double_attribute(const std::string& name) const {
  const std::string object = path_ + "@" + name;
  OpenAttribute a = open_scalar_attribute(id(), file_, object, name, H5T_FLOAT);
  double v = 0.0;
  check(H5Aread(a.attr.get(), H5T_NATIVE_DOUBLE, &v), "H5Aread", object);
  return v;
}

std::int64_t Object::read_int64_attribute(const std::string& name) const {
  const std::string object = path_ + "@" + name;
  OpenAttribute a = open_scalar_attribute(id(), file_, object, name, H5T_INTEGER);
  std::int64_t v = 0;
  check(H5Aread(a.attr.get(), H5T_NATIVE_INT64, &v), "H5Aread", object);
  return v;
}

// ---- Dataset, Group ------------------------------------------------------------------------

std::vector<hsize_t> Dataset::dims() const {
  Dataspace space(Handle(H5Dget_space(id()), H5Sclose));
  if (space.id() < 0) fail("H5Dget_space", path_);
  return space.dims();
}

// An object creation property list of class `cls` (group, dataset, file) without the
// access, modification, change and birth times HDF5 stores by default: the same content
// gives the same bytes, so a report regenerated from the same cache leaves a tracked
// evaluations.h5 as it was (and a record's only clock is its finished_utc attribute).
static Handle untimed(hid_t cls, const std::string& object) {
  Handle p(H5Pcreate(cls), H5Pclose);
  if (!p.valid() || H5Pset_obj_track_times(p.get(), false) < 0) throw_error("H5Pset_obj_track_times", "", object);
  return p;
}

Group Group::create_group(const std::string& name) {
  const std::string object = child_path(name);
  Handle gcpl = untimed(H5P_GROUP_CREATE, object);
  Handle g(H5Gcreate2(id(), name.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose);
  if (!g.valid()) fail("H5Gcreate2", object);
  return Group(std::move(g), file_, object);
}

Group Group::open_group(const std::string& name) const {
  const std::string object = child_path(name);
  Handle g(H5Gopen2(id(), name.c_str(), H5P_DEFAULT), H5Gclose);
  if (!g.valid()) fail("H5Gopen2", object);
  return Group(std::move(g), file_, object);
}

bool Group::exists(const std::string& name) const {
  const htri_t r = H5Lexists(id(), name.c_str(), H5P_DEFAULT);
  check(r, "H5Lexists", child_path(name));
  return r > 0;
}

Dataset Group::open_dataset(const std::string& name) const {
  const std::string object = child_path(name);
  Handle d(H5Dopen2(id(), name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!d.valid()) fail("H5Dopen2", object);
  return Dataset(std::move(d), file_, object);
}

template <class T>
Dataset Group::write_array(const std::string& name, const T* data,
                           const std::vector<hsize_t>& dims) {
  const std::string object = child_path(name);
  Dataspace space = Dataspace::simple(dims);
  Handle dcpl = untimed(H5P_DATASET_CREATE, object);
  Handle d(H5Dcreate2(id(), name.c_str(), Type<T>::file(), space.id(), H5P_DEFAULT, dcpl.get(),
                      H5P_DEFAULT),
           H5Dclose);
  if (!d.valid()) fail("H5Dcreate2", object);
  hsize_t total = 1;
  for (hsize_t n : dims) total *= n;
  // HDF5 rejects a null buffer even for zero elements (an empty vector's data() may be null).
  if (total > 0)
    check(H5Dwrite(d.get(), Type<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "H5Dwrite",
          object);
  return Dataset(std::move(d), file_, object);
}

template <class T>
std::vector<T> Group::read_array(const std::string& name, int rank, std::size_t cols) const {
  Dataset d = open_dataset(name);
  const std::string& object = d.path();
  Handle type(H5Dget_type(d.id()), H5Tclose);
  if (!type.valid()) fail("H5Dget_type", object);
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls != Type<T>::cls)
    throw_mismatch(file_, object, std::string("dataset is of class ") + class_name(cls) +
                                      ", expected " + class_name(Type<T>::cls));
  const std::vector<hsize_t> dims = d.dims();
  if (static_cast<int>(dims.size()) != rank)
    throw_mismatch(file_, object, "dataset has rank " + std::to_string(dims.size()) +
                                      ", expected " + std::to_string(rank));
  if (rank == 2 && dims[1] != cols)
    throw_mismatch(file_, object, "dataset has " + std::to_string(dims[1]) +
                                      " columns, expected " + std::to_string(cols));
  hsize_t total = 1;
  for (hsize_t n : dims) {
    if (n != 0 && total > std::numeric_limits<std::size_t>::max() / sizeof(T) / n)
      throw_mismatch(file_, object, "dataset extent overflows memory");
    total *= n;
  }
  // A corrupt extent must not make us allocate (and zero) gigabytes before HDF5 notices:
  // a contiguous dataset's storage has to hold every element.
  Handle dcpl(H5Dget_create_plist(d.id()), H5Pclose);
  if (!dcpl.valid()) fail("H5Dget_create_plist", object);
  if (total > 0 && H5Pget_layout(dcpl.get()) == H5D_CONTIGUOUS &&
      H5Dget_storage_size(d.id()) < total * H5Tget_size(type.get()))
    throw_mismatch(file_, object, "dataset storage is smaller than its extent");
  std::vector<T> out(static_cast<std::size_t>(total));
  if (total > 0)
    check(H5Dread(d.id(), Type<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), "H5Dread",
          object);
  return out;
}

Dataset Group::write_doubles(const std::string& name, const std::vector<double>& v) {
  return write_array(name, v.data(), {v.size()});
}
Dataset Group::write_uint8s(const std::string& name, const std::vector<std::uint8_t>& v) {
  return write_array(name, v.data(), {v.size()});
}
Dataset Group::write_uint32s(const std::string& name, const std::vector<std::uint32_t>& v) {
  return write_array(name, v.data(), {v.size()});
}
Dataset Group::write_int64s(const std::string& name, const std::vector<std::int64_t>& v) {
  return write_array(name, v.data(), {v.size()});
}
std::vector<double> Group::read_doubles(const std::string& name) const {
  return read_array<double>(name, 1, 0);
}
std::vector<std::uint8_t> Group::read_uint8s(const std::string& name) const {
  return read_array<std::uint8_t>(name, 1, 0);
}
std::vector<std::uint32_t> Group::read_uint32s(const std::string& name) const {
  return read_array<std::uint32_t>(name, 1, 0);
}
std::vector<std::int64_t> Group::read_int64s(const std::string& name) const {
  return read_array<std::int64_t>(name, 1, 0);
}

Dataset Group::write_doubles_2d(const std::string& name, const std::vector<double>& row_major,
                                std::size_t cols) {
  if (cols == 0 || row_major.size() % cols != 0)
    throw_mismatch(file_, child_path(name), "write_doubles_2d: " +
                                                std::to_string(row_major.size()) +
                                                " values do not form rows of " +
                                                std::to_string(cols));
  return write_array(name, row_major.data(), {row_major.size() / cols, cols});
}

std::vector<double> Group::read_doubles_2d(const std::string& name, std::size_t cols) const {
  return read_array<double>(name, 2, cols);
}

// ---- File ---------------------------------------------------------------------------------

namespace {

// Strong close degree: H5Fclose closes the descriptor even if some object is still open.
Handle strong_close_fapl(const std::string& path) {
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (!fapl.valid() || H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG) < 0)
    throw_error("H5Pset_fclose_degree", path, "/");
  return fapl;
}

}  // namespace

File File::create(const std::string& path) {
  silence_errors();
  Handle fapl = strong_close_fapl(path);
  Handle fcpl = untimed(H5P_FILE_CREATE, "/");
  Handle f(H5Fcreate(path.c_str(), H5F_ACC_EXCL, fcpl.get(), fapl.get()), H5Fclose);
  if (!f.valid()) throw_error("H5Fcreate", path, "/");
  return File(std::move(f), path, "/");
}

File File::create_in_memory(const std::string& path) {
  silence_errors();
  Handle fapl = strong_close_fapl(path);
  // 1 MiB growth steps; no backing store: the image is written by write_atomically.
  if (H5Pset_fapl_core(fapl.get(), 1 << 20, 0) < 0) throw_error("H5Pset_fapl_core", path, "/");
  // A unique name: HDF5 identifies open files by name, and two writers of one path (two
  // threads storing the same point) must not meet.
  const std::string name = temp_sibling_path(path) + ".mem";
  Handle fcpl = untimed(H5P_FILE_CREATE, "/");
  Handle f(H5Fcreate(name.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()), H5Fclose);
  if (!f.valid()) throw_error("H5Fcreate (in memory)", path, "/");
  return File(std::move(f), path, "/");
}

std::vector<unsigned char> File::image_and_close() {
  flush();
  const ssize_t size = H5Fget_file_image(id(), nullptr, 0);
  if (size < 0) fail("H5Fget_file_image", "/");
  // The image lands behind the seal's block, so sealing does not copy it (a checkpoint of
  // a large scene is hundreds of MB).
  std::vector<unsigned char> image(kSealBytes + static_cast<std::size_t>(size));
  if (H5Fget_file_image(id(), image.data() + kSealBytes, static_cast<std::size_t>(size)) != size)
    fail("H5Fget_file_image", "/");
  close();
  seal_image(image);
  return image;
}

bool File::write_atomically(const std::string& path, bool replace) {
  const std::vector<unsigned char> image = image_and_close();
  return write_file_atomically(path, image.data(), image.size(), replace);
}

File File::open(const std::string& path, unsigned flags, const char* op) {
  silence_errors();
  Handle fapl = strong_close_fapl(path);
  Handle f(H5Fopen(path.c_str(), flags, fapl.get()), H5Fclose);
  if (!f.valid()) throw_error(op, path, "/");
  return File(std::move(f), path, "/");
}

File File::open_read_only(const std::string& path) {
  std::string damaged;
  try {
    damaged = seal_mismatch(path);
  } catch (const std::exception& e) {
    throw Hdf5Error("HDF5 H5Fopen (read-only) failed (file '" + path + "'): " + e.what());
  }
  if (!damaged.empty()) throw Hdf5Error("file '" + path + "' is damaged: " + damaged);
  return open(path, H5F_ACC_RDONLY, "H5Fopen (read-only)");
}

bool is_unsealed_hdf5(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char head[sizeof kHdf5Signature] = {};
  in.read(reinterpret_cast<char*>(head), sizeof head);
  return in && std::equal(std::begin(kHdf5Signature), std::end(kHdf5Signature), head);
}

bool has_intact_seal(const std::string& path) {
  // seal_mismatch says "" for an unsealed file too, and throws for one it cannot read.
  if (is_unsealed_hdf5(path)) return false;
  try {
    return seal_mismatch(path).empty();
  } catch (const std::exception&) {
    return false;
  }
}

File File::open_sealed_read_only(const std::string& path) {
  if (is_unsealed_hdf5(path)) {
    throw Hdf5Error("file '" + path +
                    "' has no seal: an HDF5 file this program did not write, or a record written before "
                    "records were sealed; such a file is not parsed, since damage to it could crash "
                    "libhdf5 (scripts/seal_legacy_records.py seals an old cache known to be good)");
  }
  return open_read_only(path);
}

File File::open_read_write(const std::string& path) {
  return open(path, H5F_ACC_RDWR, "H5Fopen (read-write)");
}

void File::flush() { check(H5Fflush(id(), H5F_SCOPE_GLOBAL), "H5Fflush", "/"); }

void File::close() { check(h_.close(), "H5Fclose", "/"); }

}  // namespace h5

// ---- file-system helpers --------------------------------------------------------------------

std::string temp_sibling_path(const std::string& path) {
  std::random_device rd;
  const std::uint64_t r = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  std::ostringstream s;
  s << path << ".tmp." << ::getpid() << "." << std::hex << r;
  return s.str();
}

std::string write_temporary(const std::string& path, const void* data, std::size_t size) {
  const std::string tmp = temp_sibling_path(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw std::system_error(errno, std::generic_category(), "create '" + tmp + "'");
  auto fail = [&](const char* what) {
    const int e = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    throw std::system_error(e, std::generic_category(), std::string(what) + " '" + tmp + "' (for '" + path + "')");
  };
  const auto* bytes = static_cast<const unsigned char*>(data);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd, bytes + done, size - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("write");
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) fail("fsync");  // data on disk before a name points at it
  if (::close(fd) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw std::system_error(e, std::generic_category(), "close '" + tmp + "' (for '" + path + "')");
  }
  return tmp;
}

bool write_file_atomically(const std::string& path, const void* data, std::size_t size, bool replace) {
  const std::string tmp = write_temporary(path, data, size);
  try {
    if (replace) {
      rename_file(tmp, path);
    } else if (!rename_file_unless_present(tmp, path)) {
      ::unlink(tmp.c_str());
      return false;
    }
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  fsync_parent_dir(path);  // the rename survives a power cut too
  return true;
}

void fsync_parent_dir(const std::string& path) {
  // Best effort: some file systems refuse fsync on a directory, and the rename itself is
  // already atomic; this only makes it survive a power cut.
  std::string dir = std::filesystem::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

void rename_file(const std::string& from, const std::string& to) {
  if (std::rename(from.c_str(), to.c_str()) != 0)
    throw std::system_error(errno, std::generic_category(),
                            "rename '" + from + "' -> '" + to + "'");
}

bool rename_file_unless_present(const std::string& from, const std::string& to) {
  if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0) return true;
  if (errno == EEXIST) return false;
  if (errno != EINVAL && errno != ENOSYS)
    throw std::system_error(errno, std::generic_category(), "rename '" + from + "' -> '" + to + "'");
  // No RENAME_NOREPLACE here: a hard link is made only where no name exists.
  if (::link(from.c_str(), to.c_str()) != 0) {
    if (errno == EEXIST) return false;
    throw std::system_error(errno, std::generic_category(), "link '" + from + "' -> '" + to + "'");
  }
  ::unlink(from.c_str());
  return true;
}

}  // namespace study
