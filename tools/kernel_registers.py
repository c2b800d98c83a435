"""Registers per thread of every kernel for sm_90 (H100, H200), read from the cubins that Warp's
NVRTC builds on this machine, no GPU needed: the EIATTR_REGCOUNT records (attribute 0x2f) of each
cubin's .nv.info section. They match what `wp.get_cuda_kernel_properties` reports on the card.

    python tools/kernel_registers.py
"""
import glob
import os
import struct
import tempfile

import warp as wp

import warpsph.kernels.damage as damage
import warpsph.kernels.kinematics as kinematics
import warpsph.kernels.momentum as momentum
import warpsph.kernels.neighbours as neighbours

ELF_SECTION = "<IIQQQQIIQQ"  # Elf64_Shdr: name, type, flags, addr, offset, size, link, info, addralign, entsize
EIATTR_REGCOUNT = 0x2F
EIFMT_SVAL = 0x04  # a record with a 2-byte size and that many bytes of value


def register_counts(path: str) -> dict[str, int]:
    """{kernel symbol: registers per thread} of one cubin."""
    data = open(path, "rb").read()
    (section_table,) = struct.unpack_from("<Q", data, 0x28)
    entry_size, count, names_index = struct.unpack_from("<HHH", data, 0x3A)
    sections = [struct.unpack_from(ELF_SECTION, data, section_table + k * entry_size) for k in range(count)]

    def string(table, offset):
        start = table[4] + offset
        return data[start: data.index(b"\0", start)].decode()

    by_name = {string(sections[names_index], s[0]): s for s in sections}
    symbols, symbol_names, info = by_name[".symtab"], by_name[".strtab"], by_name[".nv.info"]
    counts = {}
    offset, end = info[4], info[4] + info[5]
    while offset < end:
        form, attribute, size = data[offset], data[offset + 1], struct.unpack_from("<H", data, offset + 2)[0]
        if attribute == EIATTR_REGCOUNT:
            symbol, registers = struct.unpack_from("<II", data, offset + 4)
            (name,) = struct.unpack_from("<I", data, symbols[4] + 24 * symbol)  # Elf64_Sym: 24 bytes, name first
            counts[string(symbol_names, name)] = registers
        offset += 4 + (size if form == EIFMT_SVAL else 0)
    return counts


def main() -> None:
    wp.config.quiet = True
    out = tempfile.mkdtemp(prefix="warpsph-aot-")
    for module in (neighbours, kinematics, damage, momentum):
        wp.compile_aot_module(module, arch=90, module_dir=out, use_ptx=False)
    for cubin in sorted(glob.glob(os.path.join(out, "**", "*.cubin"), recursive=True)):
        for kernel, registers in register_counts(cubin).items():
            print(f"{kernel.split('_cuda_kernel_forward')[0].rsplit('_', 1)[0]:32s} {registers:4d} registers")


if __name__ == "__main__":
    main()
