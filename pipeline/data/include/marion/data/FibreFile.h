#pragma once
// Centre-line files: legacy VTK POLYDATA lines (MitoGraph's and the Allen
// Institute's skeletons), SWC neuron morphologies (neuromorpho.org) and plain
// text polylines. Coordinates come back exactly as in the file (unit
// conversion is the caller's). Fibres with zero or one point, and repeated
// points, are kept as they are (a later stage filters them). Every reader
// throws IoError when the file cannot be read and DataFileError naming the
// file and the line (text) or byte offset (binary) where it is malformed.

#include <marion/core/Export.h>
#include <marion/data/FibreSet.h>

#include <filesystem>

namespace marion {

// The fibres in `file`, read by its extension (.vtk, .swc, .txt or .xyz, any
// case); throws DataFileError for another extension, and as the reader it picks.
[[nodiscard]] MARION_EXPORT FibreSet readFibres(const std::filesystem::path& file);

// The LINES of a legacy VTK POLYDATA file (2.0 to 5.1, ASCII or big-endian
// BINARY, also 5.1's OFFSETS/CONNECTIVITY), one fibre per line cell. Radii
// come from a POINT_DATA scalar named like "radius" (or half of one named like
// "width" or "diameter"); ids from a CELL_DATA scalar "fibre_id" when present,
// else the line's index among the lines. Throws DataFileError for a malformed
// file, or one with a surface but no lines.
[[nodiscard]] MARION_EXPORT FibreSet readVtkFibres(const std::filesystem::path& file);

// The neuron of an SWC file (`n type x y z radius parent`, parent -1 for a
// root, ids in any order) as unbranched segments: each runs from a root or
// branch point to a leaf or branch point, a branch point repeated as the first
// point of every child segment; with radii. Ids are the segments' order.
// Throws DataFileError for a missing parent, a duplicate id or a cycle.
[[nodiscard]] MARION_EXPORT FibreSet readSwc(const std::filesystem::path& file);

// The polylines of a text file: `x y z` or `x y z radius` per line (radii on
// all lines or none), blank lines between fibres, `#` starts a comment. Ids
// are the fibres' order.
[[nodiscard]] MARION_EXPORT FibreSet readFibreText(const std::filesystem::path& file);

enum class VtkEncoding { Ascii, Binary };

// Writes `fibres` as legacy VTK 3.0 POLYDATA LINES, atomically, with radii
// as POINT_DATA "radius" and ids as CELL_DATA "fibre_id", so readVtkFibres
// gives back the same set. Throws DataError when the set has more points than
// the format's 32-bit indices allow and IoError when it cannot write.
MARION_EXPORT void writeVtkFibres(const std::filesystem::path& file, const FibreSet& fibres,
                                  VtkEncoding encoding = VtkEncoding::Binary);

// Writes `fibres` as plain text (see readFibreText), atomically, with
// shortest round-trip decimals. The format keeps neither ids nor fibres
// without points: ids read back as 0, 1, ... and empty fibres are left out.
// Throws IoError when it cannot write.
MARION_EXPORT void writeFibreText(const std::filesystem::path& file, const FibreSet& fibres);

} // namespace marion
